// `stal3d export`: a training checkpoint reduced to what inference needs (the model zoo's files):
// weights, buffers and the metadata, without the optimizer moments and the adversarial branch.

#include <fmt/format.h>

#include <filesystem>
#include <iostream>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/trainers/checkpoint/checkpoint_model.h"

namespace stal3d::cli {
namespace {

struct ExportOptions {
  std::string checkpoint;
  std::string out;
};

void run_export(const ExportOptions& o) {
  const nlohmann::json meta = trainers::export_model_weights(o.checkpoint, o.out);
  const double in_mb = static_cast<double>(std::filesystem::file_size(o.checkpoint)) / (1 << 20);
  const double out_mb = static_cast<double>(std::filesystem::file_size(o.out)) / (1 << 20);
  const std::string name =
      meta.contains("experiment") && meta["experiment"].is_object() ? meta["experiment"].value("name", "?") : "?";
  std::cout << fmt::format("exported {} ({}) to {}: {:.2f} MB (the checkpoint was {:.2f} MB)\n", o.checkpoint, name,
                           o.out, out_mb, in_mb);
}

}  // namespace

void register_export(CLI::App& app, Action* action) {
  auto o = std::make_shared<ExportOptions>();
  CLI::App* sub = app.add_subcommand("export", "a checkpoint's weights alone, for infer / viz / eval / adapt.init_checkpoint");
  sub->add_option("--checkpoint", o->checkpoint, "checkpoint written by stal3d train")->required()->check(CLI::ExistingFile);
  sub->add_option("--out", o->out, "the exported file (written atomically)")->required();
  sub->callback([o, action] { *action = [o] { run_export(*o); }; });
}

}  // namespace stal3d::cli
