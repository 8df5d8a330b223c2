// `stal3d train`: runs an experiment config (Stage I pre-training and / or Stage II adaptation)
// into output/<experiment>/<tag>/, resumable with --resume. Data-parallel with --nproc N on this
// machine, or one rank of a job across machines with --rank / --world-size / --master-addr /
// --master-port (or torchrun's RANK / WORLD_SIZE / MASTER_ADDR / MASTER_PORT environment).

#include <ATen/Parallel.h>
#include <c10/util/Exception.h>

#include <cstdlib>
#include <iostream>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/cli/precision_option.h"
#include "stal3d/config/experiment_config.h"
#include "stal3d/trainers/distributed/local_launcher.h"
#include "stal3d/trainers/trainer.h"

namespace stal3d::cli {
namespace {

struct TrainCommandOptions {
  std::string config;
  std::vector<std::string> overlays;
  std::vector<std::string> overrides;
  std::string precision;
  std::string output;
  bool resume = false;
  bool no_progress = false;
  int nproc = 1;
  trainers::dist::DistOptions dist;
};

// Tests kill one rank of a job this way (STAL3D_TEST_CRASH_RANK defaults to every rank).
int64_t test_crash_after_steps(int rank) {
  const char* steps = std::getenv("STAL3D_TEST_CRASH_AFTER_STEPS");
  if (steps == nullptr) return -1;
  const char* only = std::getenv("STAL3D_TEST_CRASH_RANK");
  if (only != nullptr && std::atoi(only) != rank) return -1;
  return std::atoll(steps);
}

// STAL3D_TIMING=1: each pass's forward and backward seconds per part of the detector, on stderr.
void print_pass_times(const std::string& pass, const nn::StageTimes& t, int64_t voxels) {
  std::cerr << pass << "forward " << nn::StageTimes::format(t.forward) << "\n"
            << pass << "backward (with the adversarial branch's) " << nn::StageTimes::format(t.backward) << "; "
            << voxels << " voxels\n";
}

void run_train(TrainCommandOptions o) {
  if (o.nproc > 1) {
    trainers::dist::LaunchOptions lo;
    lo.nproc = o.nproc;
    lo.threads_per_rank = std::max(1, at::get_num_threads() / o.nproc);
    if (const char* tmp = std::getenv("TMPDIR"); tmp != nullptr && *tmp != '\0') lo.temp_dir = tmp;
    const int code = trainers::dist::launch_local_ranks(trainers::dist::own_command_line(), lo);
    TORCH_CHECK(code == 0, "train --nproc ", o.nproc, ": a rank failed (exit status ", code,
                "); the run folder keeps the last checkpoint: rerun with --resume");
    return;
  }
  append_precision_override(o.precision, &o.overrides);
  config::ExperimentConfig cfg = config::load_experiment_config(o.config, o.overrides, o.overlays);
  trainers::TrainerOptions to;
  to.output_dir = o.output;
  to.resume = o.resume;
  to.progress = !o.no_progress;
  trainers::dist::DistOptions dist = o.dist;  // flags, else the environment (CLI11 envname)
  // The ranks --nproc starts meet in the launcher's private file store.
  if (const char* f = std::getenv("STAL3D_DIST_STORE_FILE"); f != nullptr && *f != '\0') dist.store_file = f;
  to.on_step = trainers::crash_after_steps(test_crash_after_steps(dist.rank));
  if (std::getenv("STAL3D_TIMING") != nullptr) to.on_pass_timed = print_pass_times;
  if (dist.distributed()) {
    try {
      to.process_group = std::make_shared<trainers::dist::ProcessGroup>(dist);
    } catch (const c10::Error& e) {
      TORCH_CHECK(false, "rank ", dist.rank, ": ", e.what_without_backtrace());
    }
  }
  trainers::Trainer trainer(std::move(cfg), to);
  nlohmann::json report;
  try {
    report = trainer.run();
  } catch (const c10::Error& e) {
    if (!dist.distributed()) throw;
    TORCH_CHECK(false, "rank ", dist.rank, ": ", e.what_without_backtrace());
  }
  if (dist.rank != 0) return;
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
  sub->add_option("--overlay", options->overlays,
                  "JSON merged over the config before --set, e.g. a task (configs/experiments/paper/tasks/*.json); "
                  "repeatable, in order");
  sub->add_option("--set", options->overrides, "override a config value: key.sub=value (JSON or a plain string)");
  add_precision_option(sub, &options->precision);
  sub->add_option("--output", options->output, "run folder (default output/<experiment>/<tag>)");
  sub->add_flag("--resume", options->resume, "continue the run in the output folder from its last checkpoint");
  sub->add_flag("--no-progress", options->no_progress, "log lines instead of a progress bar");
  auto& d = options->dist;
  sub->add_option("--nproc", options->nproc, "data-parallel ranks on this machine (each gets threads / N)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--rank", d.rank, "this process's rank in a multi-machine job")->envname("RANK");
  sub->add_option("--world-size", d.world_size, "ranks in the job")->envname("WORLD_SIZE")->check(CLI::PositiveNumber);
  sub->add_option("--master-addr", d.master_addr, "rank 0's address, where the rendezvous store runs")
      ->envname("MASTER_ADDR");
  sub->add_option("--master-port", d.master_port, "the rendezvous port")->envname("MASTER_PORT");
  sub->add_option("--dist-interface", d.interface, "network interface for Gloo")->envname("GLOO_SOCKET_IFNAME");
  sub->add_option("--dist-addr", d.local_addr, "this rank's address for Gloo (default: from the host name)");
  sub->add_option("--dist-token", d.token,
                  "the job's secret, the same on every rank of a multi-machine job (the store admits only processes "
                  "that prove it; --nproc makes its own)")
      ->envname("STAL3D_DIST_TOKEN");
  sub->add_option("--dist-timeout", d.timeout_s, "seconds a rank waits for its peers before stopping with an error")
      ->envname("STAL3D_DIST_TIMEOUT");
  sub->callback([options, action] { *action = [options] { run_train(*options); }; });
}

}  // namespace stal3d::cli
