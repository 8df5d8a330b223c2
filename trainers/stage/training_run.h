#pragma once
// What one run of the Trainer is made of, shared by its stages: the experiment, the run folder and
// its checkpoints, the replicas, the detector and the adaptation methods, the data splits, the
// pseudo-label rounds, and the step count that ties metrics and checkpoints together. Internal to
// the trainers (stal3d/trainers/trainer.h is the public face).

#include <nlohmann/json.hpp>

#include <chrono>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "stal3d/common/progress_bar.h"
#include "stal3d/config/experiment_config.h"
#include "stal3d/data/dataset.h"
#include "stal3d/trainers/adaptation/adaptation_methods.h"
#include "stal3d/trainers/checkpoint/checkpoint_set.h"
#include "stal3d/trainers/distributed/replicas.h"
#include "stal3d/trainers/logging/epoch_summary.h"
#include "stal3d/trainers/optim/one_cycle.h"
#include "stal3d/trainers/pseudo_label/pseudo_label_round.h"
#include "stal3d/trainers/run/run_folder.h"
#include "stal3d/trainers/trainer.h"

namespace stal3d::trainers {

// One stage's optimizer, one-cycle curve and position (epochs are counted per stage).
struct StageRun {
  std::string stage;
  int64_t epochs = 0;
  int64_t iters_per_epoch = 0;
  std::unique_ptr<AdamOneCycle> optimizer;
  double grad_norm_clip = 0;  // <= 0: no clipping
  CheckpointState state;
};

struct TrainingRun {
  TrainingRun(config::ExperimentConfig c, TrainerOptions o);

  config::ExperimentConfig cfg;
  TrainerOptions opt;
  Replicas replicas;
  std::unique_ptr<RunFolder> folder;
  std::unique_ptr<CheckpointSet> checkpoints;
  bool tty = false;
  std::ostream quiet{nullptr};  // where the other ranks' progress bars go

  nn::Detector model{nullptr};
  nn::LossComposer losses;  // the running stage's loss weights
  AdaptationMethods methods;
  nlohmann::json model_json;  // the model config as read, stored in checkpoints for `stal3d infer`

  std::shared_ptr<data::Dataset> source_train, target_train, target_plain, target_val;
  std::unique_ptr<PseudoLabelRounds> rounds;

  int64_t run_step = 0;           // optimizer steps of the whole run (both stages), the metrics' "step"
  int64_t steps_this_process = 0;
  int64_t empty_batches = 0;      // batches with no voxel in the model's range
  std::chrono::steady_clock::time_point step_start;
  EpochSummary epoch_summary;
  std::string resume_path;        // the checkpoint a resume starts from
  nlohmann::json evals = nlohmann::json::array();

  bool is_main() const { return replicas.is_main(); }
  void say(const std::string& line) { folder->say(line); }
  void append_metrics(const nlohmann::json& line) { folder->append_metrics(line); }

  // Opens the run folder, builds the detector and the methods, opens the splits.
  void prepare();
  StageRun make_stage(const std::string& stage, int64_t epochs, int64_t iters_per_epoch, OneCycleOptions optim);

  std::vector<at::Tensor> trainable() const;
  void sync_replicas();     // rank 0's weights everywhere
  void sync_statistics();   // running statistics averaged over the ranks
  void set_domain(bool target);

  // A stage's checkpoint: `resume` reads resume_path back into the model, methods and optimizer
  // (the metrics were cut back to it by restore_metrics when the run found its resume point).
  void save(StageRun& run, const std::string& name);
  void save_epoch(StageRun& run);
  void resume(StageRun& run);
  // Lines written after the checkpoint belong to steps that will run again.
  void restore_metrics(const CheckpointState& state);

  // Evaluation on the target val split (rank 0; the others wait).
  void evaluate(const std::string& name, const std::string& stage, int64_t epoch);
  std::unique_ptr<ProgressBar> bar(const StageRun& run, int64_t epoch);
  int64_t current_round() const { return rounds ? rounds->current_round() : -1; }

 private:
  // To `name`, or the stage's next epoch file when none is given.
  void write_checkpoint(StageRun& run, const std::optional<std::string>& name);
  void evaluate_here(const std::string& name, const std::string& stage, int64_t epoch);
};

inline double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::shared_ptr<data::Dataset> open_split(const config::DomainSetup& d, const std::string& split, int64_t max_frames);

}  // namespace stal3d::trainers
