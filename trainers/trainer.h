#pragma once
// The Trainer runs an experiment: Stage I (supervised pre-training on the labelled source) and
// Stage II (the paper's Algorithm 1: pseudo-label rounds on the unlabelled target merged into a
// memory bank, then joint source + target epochs with the configured losses), with a checkpoint
// every epoch, resume after a crash, evaluation on the target val split and the run folder:
//
//   output/<experiment>/<tag>/
//     config.json     resolved experiment (after _base_ and --set)
//     log.txt         everything printed
//     metrics.jsonl   one line per step (loss terms, lr), per round (pseudo-label stats), per eval
//     ckpt/           <stage>_epoch_<e>.pt, <stage>_final.pt, latest.txt
//     ps_label/       round_<k>.json
//     eval/<name>/    KITTI result files, result.txt / result.json / summary.json
//     plots/          PNG curves
//     report.json     final and best evaluation

#include <nlohmann/json.hpp>

#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "stal3d/config/experiment_config.h"
#include "stal3d/modules/detectors/stage_times.h"
#include "stal3d/trainers/adaptation/adaptation_method.h"
#include "stal3d/trainers/distributed/process_group.h"

namespace stal3d::trainers {

struct TrainerOptions {
  std::string output_dir;        // empty = output/<name>/<tag>
  bool resume = false;           // continue from ckpt/latest.txt
  bool progress = true;          // progress bar on a terminal, log lines otherwise
  // Called after every optimizer step with the number of steps this process has taken; what it
  // throws ends the run there (tests stop a run this way, as a kill would, with SimulatedCrash).
  std::function<void(int64_t steps)> on_step;
  // When set, the detector times each domain pass and hands the times to it with the pass's
  // prefix ("src/", "tgt/" or "" in Stage I) and its voxel count.
  std::function<void(const std::string& pass, const nn::StageTimes& times, int64_t voxels)> on_pass_timed;
  // Adaptation methods of the embedding code, run after the adapt block's ones (adaptation/
  // adaptation_method.h says what a method is); made once the detector exists.
  std::function<AdaptationMethods(const config::ExperimentConfig& config)> extra_methods;
  // Data-parallel training: this process is one rank of the group (null: a single process). Ranks
  // shard the source and target frames per epoch, average gradients before each optimizer step and
  // label the target split together; rank 0 alone writes the run folder. BatchNorm running
  // statistics are averaged over the ranks before every pseudo-label round, evaluation and
  // checkpoint (there is no SyncBatchNorm: during training each rank normalises with its own batch,
  // as DDP does without SyncBN). Resuming reads the run folder on every rank (a shared file system
  // when the ranks are on several machines).
  std::shared_ptr<dist::ProcessGroup> process_group;
};

// What a test's simulated kill throws.
struct SimulatedCrash : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// An on_step callback that throws SimulatedCrash once `steps` steps were taken (none when < 0).
std::function<void(int64_t)> crash_after_steps(int64_t steps);

struct TrainingRun;  // stage/training_run.h

class Trainer {
 public:
  Trainer(config::ExperimentConfig config, TrainerOptions options);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  // Runs (or resumes) every enabled stage and the final evaluation; returns report.json's content.
  nlohmann::json run();

  const std::string& output_dir() const;

 private:
  std::unique_ptr<TrainingRun> s_;
};

}  // namespace stal3d::trainers
