#pragma once
// Anchor generator of OpenPCDet's AnchorHeadTemplate (align_center false): per class, anchors on a
// grid that includes both borders of the point-cloud range (step (max - min) / (n - 1)), one per
// size x rotation, centred at bottom_height + dz / 2. Flattened in (y, x, class, size, rotation)
// order, the order of the head's outputs.

#include <ATen/core/Tensor.h>

#include <string>
#include <vector>

namespace stal3d::nn {

struct AnchorClassConfig {
  std::string name;
  std::vector<std::vector<double>> sizes;  // each [dx, dy, dz]
  std::vector<double> rotations{0.0, 1.57};
  std::vector<double> bottom_heights{0.0};
  double matched_threshold = 0.6;
  double unmatched_threshold = 0.45;
};

// Anchors per BEV location over all classes (sum of sizes x rotations x bottom heights).
int64_t anchors_per_location(const std::vector<AnchorClassConfig>& classes);

// [H * W * A, 7] anchors for a feature map of `feature_size` = (W along x, H along y) cells over
// `point_cloud_range` (x_min, y_min, z_min, x_max, y_max, z_max). `class_of_anchor` (optional)
// receives the 1-based class id of each anchor.
at::Tensor generate_anchors(const std::vector<AnchorClassConfig>& classes, const std::vector<int64_t>& feature_size,
                            const std::vector<double>& point_cloud_range, at::Tensor* class_of_anchor = nullptr);

}  // namespace stal3d::nn
