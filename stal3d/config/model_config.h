#pragma once
// The detector config file (configs/models/*.json) -> validated typed options.

#include <nlohmann/json.hpp>

#include <string>

#include "stal3d/modules/detectors/second_iou.h"

namespace stal3d::config {

struct VoxelizationConfig {
  int64_t max_points_per_voxel = 5;
  int64_t max_voxels_train = 16000;
  int64_t max_voxels_test = 40000;
};

struct ModelConfig {
  std::string name;
  nn::SecondIoUOptions model;
  VoxelizationConfig voxelization;
};

// `source` names the origin in error messages (a file name).
ModelConfig parse_model_config(const nlohmann::json& json, const std::string& source);
ModelConfig load_model_config(const std::string& path);

}  // namespace stal3d::config
