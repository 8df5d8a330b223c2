// The `stal3d` command line: global runtime flags plus one subcommand per job.
#include <CLI/CLI.hpp>
#include <c10/util/Exception.h>
#include <torch/version.h>

#include <iostream>

#include "stal3d/cli/commands.h"
#include "stal3d/common/runtime.h"
#include "stal3d/version.h"

int main(int argc, char** argv) {
  stal3d::RuntimeOptions runtime = stal3d::runtime_options_from_env();
  CLI::App app{"stal3d: cross-domain LiDAR 3D object detection (SECOND-IoU + STAL3D) on LibTorch"};
  app.set_version_flag("--version", std::string("stal3d ") + STAL3D_VERSION_STRING +
                                        " (LibTorch " + TORCH_VERSION + ", CPU)");
  app.add_option("--threads", runtime.num_threads,
                 "intra-op threads (0 = all cores; env STAL3D_NUM_THREADS)")
      ->check(CLI::NonNegativeNumber);
  bool default_malloc = !runtime.tune_allocator;
  app.add_flag("--default-malloc", default_malloc,
               "keep glibc's default allocator settings (env STAL3D_TUNE_MALLOC=0)");
  app.require_subcommand(1);

  stal3d::cli::Action action;
  stal3d::cli::register_ops_demo(app, &action);
  stal3d::cli::register_eval(app, &action);
  stal3d::cli::register_simulate(app, &action);
  stal3d::cli::register_dataset_stats(app, &action);
  stal3d::cli::register_beam_dropout(app, &action);
  stal3d::cli::register_import_frames(app, &action);
  stal3d::cli::register_intensity_map(app, &action);
  stal3d::cli::register_train(app, &action);
  stal3d::cli::register_infer(app, &action);
  stal3d::cli::register_viz(app, &action);
  stal3d::cli::register_compare(app, &action);
  stal3d::cli::register_paper_tables(app, &action);
  stal3d::cli::register_export(app, &action);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    runtime.tune_allocator = !default_malloc;
    stal3d::init_runtime(runtime);
    if (action) action();
  } catch (const c10::Error& e) {
    std::cerr << "stal3d: error: " << e.what_without_backtrace() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "stal3d: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
