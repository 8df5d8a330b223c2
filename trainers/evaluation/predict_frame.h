#pragma once
// The detector on one point cloud outside any dataset (`stal3d infer`, `stal3d viz`): points in
// the model's frame -> voxels (test limits) -> eval-mode forward.

#include <ATen/core/Tensor.h>

#include "stal3d/config/model_config.h"
#include "stal3d/modules/detectors/detector.h"

namespace stal3d::trainers {

// `points` [N, >= point_features] float32, already shifted into the model's frame; the first
// point_features columns are used. Returns the eval-mode output (predictions, BEV map, cls map).
nn::DetectorOutput predict_points(nn::Detector& model, const config::ModelConfig& config, const at::Tensor& points);

}  // namespace stal3d::trainers
