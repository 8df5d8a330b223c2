#pragma once
// A detector rebuilt from a checkpoint alone: the trainer stores the model config it was built
// with in the checkpoint, so `stal3d infer` / `stal3d viz` need no experiment files.

#include <nlohmann/json.hpp>

#include <array>
#include <string>

#include "stal3d/config/model_config.h"
#include "stal3d/modules/detectors/detector.h"

namespace stal3d::trainers {

struct CheckpointModel {
  config::ModelConfig config;
  nn::Detector model{nullptr};
  std::array<double, 3> target_shift_coor{0, 0, 0};  // the shift of the data the run evaluated on
  nlohmann::json meta;
};

// The model in eval mode with the checkpoint's weights, run in `precision` (the weights are FP32
// whatever precision trained them); errors name the file.
CheckpointModel load_checkpoint_model(const std::string& path, nn::Precision precision = nn::Precision::kFloat32);

// The checkpoint `in` without what only training needs (optimizer moments, the adversarial branch,
// the RNG state matters not): the detector's weights and buffers and the metadata (model config,
// experiment, target shift), with "exported_from" added; written atomically to `out`. The result
// loads wherever a checkpoint's weights are read (`stal3d infer` / `viz` / `eval`,
// `adapt.init_checkpoint`), not as a run to resume. Returns the metadata written.
nlohmann::json export_model_weights(const std::string& in, const std::string& out);

}  // namespace stal3d::trainers
