#pragma once
// The detector config file (configs/models/*.json) -> validated typed options.

#include <nlohmann/json.hpp>

#include <string>

#include "stal3d/data/collate.h"
#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/modules/losses/loss_composer.h"

namespace stal3d::config {

struct VoxelizationConfig {
  int64_t max_points_per_voxel = 5;
  int64_t max_voxels_train = 16000;
  int64_t max_voxels_test = 40000;
};

struct ModelConfig {
  std::string name;
  std::string detector = "second_iou";  // the nn::make_detector name ("detector")
  nn::SecondIoUOptions model;
  VoxelizationConfig voxelization;
  // The loss block's cls/loc/dir weights and code weights, and roi_head.iou_loss_weight.
  nn::DetectionLossWeights loss_weights;
};

// `source` names the origin in error messages (a file name).
ModelConfig parse_model_config(const nlohmann::json& json, const std::string& source);
ModelConfig load_model_config(const std::string& path);

// The model's grid with its train or test voxel limit (80 000 / 90 000 for the DA model, as ST3D's DA configs).
data::VoxelGridOptions voxel_grid(const ModelConfig& model, bool train);

}  // namespace stal3d::config
