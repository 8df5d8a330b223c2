// `stal3d train`: runs an experiment config (Stage I pre-training and / or Stage II adaptation)
// into output/<experiment>/<tag>/, resumable with --resume.

#include <c10/util/Exception.h>

#include <iostream>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/config/experiment_config.h"
#include "stal3d/trainers/trainer.h"

namespace stal3d::cli {
namespace {

struct TrainCommandOptions {
  std::string config;
  std::vector<std::string> overrides;
  std::string output;
  bool resume = false;
  bool no_progress = false;
};

void run_train(const TrainCommandOptions& o) {
  config::ExperimentConfig cfg = config::load_experiment_config(o.config, o.overrides);
  trainers::TrainerOptions to;
  to.output_dir = o.output;
  to.resume = o.resume;
  to.progress = !o.no_progress;
  trainers::Trainer trainer(std::move(cfg), to);
  const nlohmann::json report = trainer.run();
  std::cout << "report: " << trainer.output_dir() << "/report.json\n";
  if (!report["final"].is_null())
    std::cout << "final mean AP_BEV / AP_3D (moderate, R40): " << report["final"]["ap"]["mean"]["bev"].get<double>()
              << " / " << report["final"]["ap"]["mean"]["3d"].get<double>() << "\n";
}

}  // namespace

void register_train(CLI::App& app, Action* action) {
  auto options = std::make_shared<TrainCommandOptions>();
  CLI::App* sub = app.add_subcommand("train", "train an experiment: pre-training on the source, adaptation to the target");
  sub->add_option("--config", options->config, "experiment config (configs/experiments/*.json)")->required();
  sub->add_option("--set", options->overrides, "override a config value: key.sub=value (JSON or a plain string)");
  sub->add_option("--output", options->output, "run folder (default output/<experiment>/<tag>)");
  sub->add_flag("--resume", options->resume, "continue the run in the output folder from its last checkpoint");
  sub->add_flag("--no-progress", options->no_progress, "log lines instead of a progress bar");
  sub->callback([options, action] { *action = [options] { run_train(*options); }; });
}

}  // namespace stal3d::cli
