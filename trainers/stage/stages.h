#pragma once
// The Trainer's two stages over a prepared TrainingRun. A stage given a resume point continues
// from r.resume_path; otherwise it starts fresh (Stage II from the Stage-I weights).

#include "stal3d/trainers/stage/training_run.h"

namespace stal3d::trainers {

// Stage I: supervised pre-training on the labelled source (ROS and the source's augmentations).
void pretrain(TrainingRun& r, bool resume);
// Stage II, the paper's Algorithm 1: pseudo-label rounds on the target merged into the memory
// bank, joint source + target steps with the adaptation methods.
void adapt(TrainingRun& r, bool resume);

// One pseudo-label round at `epoch` (data-parallel ranks label blocks of the target split and
// share them); writes its metrics record and log line.
void pseudo_label_round(TrainingRun& r, int64_t epoch);
// The source_precision rule, before the first round: the Stage-I weights label the labelled
// source val split once and the calibrated thresholds serve every round.
void calibrate_thresholds(TrainingRun& r);

}  // namespace stal3d::trainers
