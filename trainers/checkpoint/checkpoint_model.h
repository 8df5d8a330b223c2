#pragma once
// A detector rebuilt from a checkpoint alone: the trainer stores the model config it was built
// with in the checkpoint, so `stal3d infer` / `stal3d viz` need no experiment files.

#include <nlohmann/json.hpp>

#include <array>
#include <string>

#include "stal3d/config/model_config.h"
#include "stal3d/modules/detectors/second_iou.h"

namespace stal3d::trainers {

struct CheckpointModel {
  config::ModelConfig config;
  nn::SecondIoU model{nullptr};
  std::array<double, 3> target_shift_coor{0, 0, 0};  // the shift of the data the run evaluated on
  nlohmann::json meta;
};

// The model in eval mode with the checkpoint's weights; errors name the file.
CheckpointModel load_checkpoint_model(const std::string& path);

}  // namespace stal3d::trainers
