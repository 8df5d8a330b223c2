#pragma once
// The epoch loop both stages share: per step zero the gradients, run the micro-batches (each with
// its own RoI-sampling generator), average over the ranks, step the optimizer, record the step;
// per epoch the progress bar, the epoch summary, an evaluation when due and the epoch checkpoint.

#include <ATen/core/Generator.h>

#include <functional>
#include <map>
#include <string>

#include "stal3d/trainers/stage/training_run.h"

namespace stal3d::trainers {

using StepTerms = std::map<std::string, double>;

struct EpochPlan {
  // Before an epoch's first step (pseudo-label rounds, the loaders' epoch).
  std::function<void(int64_t epoch)> begin_epoch;
  // One micro-batch's forward + backward; adds its weighted terms (micro-batch means) to `terms`.
  // `progress` is the stage's share of steps done before this step.
  std::function<void(int64_t epoch, at::Generator generator, double progress, StepTerms& terms)> micro_batch;
  // What the progress bar shows after a step.
  std::function<ProgressTerms(const StepTerms& terms, double lr)> shown;
  // Whether to evaluate after `epochs_done` epochs (never after the last: the stage's caller does).
  std::function<bool(int64_t epochs_done)> evaluate_after;
  int64_t micro_batches = 1;  // per optimizer step
};

// Runs the stage's remaining epochs, then writes <stage>_final.pt.
void run_epochs(TrainingRun& r, StageRun& run, const EpochPlan& plan);

// One domain's forward + backward. `detection`: the detector's losses join, weighed by r.losses;
// `adapting`: the adaptation methods add theirs (Stage II). Terms are logged under `prefix`,
// scaled by `scale` (1 / micro-batches); a non-finite term stops the run naming the last good
// checkpoint.
struct PassPlan {
  bool detection = true;
  bool adapting = false;
  double progress = 0;
  std::string prefix;
  double scale = 1;
};
void domain_pass(TrainingRun& r, const nn::Batch& batch, const PassPlan& plan, StepTerms& terms);

}  // namespace stal3d::trainers
