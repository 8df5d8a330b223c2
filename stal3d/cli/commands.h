#pragma once
// Each subcommand registers its options on the app and, when parsing selects it, stores the job
// to run in `*action`; main() initialises the runtime first and then runs that job.
#include <CLI/App.hpp>

#include <functional>

namespace stal3d::cli {

using Action = std::function<void()>;

void register_ops_demo(CLI::App& app, Action* action);
void register_eval(CLI::App& app, Action* action);
void register_simulate(CLI::App& app, Action* action);
void register_dataset_stats(CLI::App& app, Action* action);
void register_beam_dropout(CLI::App& app, Action* action);
void register_import_frames(CLI::App& app, Action* action);
void register_intensity_map(CLI::App& app, Action* action);
void register_train(CLI::App& app, Action* action);
void register_infer(CLI::App& app, Action* action);
void register_viz(CLI::App& app, Action* action);
void register_compare(CLI::App& app, Action* action);
void register_paper_tables(CLI::App& app, Action* action);
void register_export(CLI::App& app, Action* action);

}  // namespace stal3d::cli
