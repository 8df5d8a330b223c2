#pragma once
// The detector config file (configs/models/*.json) -> validated typed options.

#include <nlohmann/json.hpp>

#include <string>

#include "stal3d/data/collate.h"
#include "stal3d/io/json_reader.h"
#include "stal3d/modules/detectors/pv_rcnn.h"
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
  nn::SecondIoUOptions model;  // the parts every detector has
  nn::PVRCNNPartsOptions pv_rcnn;  // what PV-RCNN adds ("pv_rcnn" block; detector "pv_rcnn" only)
  VoxelizationConfig voxelization;
  // The loss block's cls/loc/dir weights and code weights, roi_head.iou_loss_weight, and
  // pv_rcnn.loss's weights.
  nn::DetectionLossWeights loss_weights;
};

// A block's 7 regression code weights (x, y, z, dx, dy, dz, heading) under `key`, `fallback` when
// absent; the error names the key. Shared by the model config's blocks (dense_head.loss, pv_rcnn.loss).
nn::CodeWeights read_code_weights(io::JsonObject& block, const std::string& key, const nn::CodeWeights& fallback);

// `source` names the origin in error messages (a file name).
ModelConfig parse_model_config(const nlohmann::json& json, const std::string& source);
ModelConfig load_model_config(const std::string& path);

// The model's grid with its train or test voxel limit (80 000 / 90 000 for the DA model, as ST3D's DA configs).
data::VoxelGridOptions voxel_grid(const ModelConfig& model, bool train);

}  // namespace stal3d::config
