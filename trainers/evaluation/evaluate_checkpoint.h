#pragma once
// `stal3d eval --config --checkpoint`: a checkpoint evaluated on an experiment's target val split.

#include <string>
#include <vector>

#include "stal3d/trainers/evaluation/evaluate_model.h"

namespace stal3d::trainers {

EvaluateResult evaluate_checkpoint(const std::string& experiment_config, const std::vector<std::string>& overrides,
                                   const std::string& checkpoint, const std::string& out_dir);

}  // namespace stal3d::trainers
