#pragma once
// One LiDAR frame as the data pipeline hands it around: points and labelled boxes in the dataset's
// shifted LiDAR frame (SHIFT_COOR added), before or after augmentation.

#include <ATen/core/Tensor.h>

#include <string>

namespace stal3d::data {

struct Frame {
  std::string id;
  at::Tensor points;      // [N, C] float32, LiDAR frame after shift_coor; columns = config point_features
  at::Tensor gt_boxes;    // [M, 7] float32 x y z dx dy dz heading (shifted frame); M may be 0
  at::Tensor gt_classes;  // [M] int64, 1..K in config class order; negative = ignored box of class |id|
  at::Tensor gt_scores;   // [M] float32, 1 for labels, the score for pseudo-labels
};

// Externally supplied boxes for one frame (ST3D pseudo-labels).
struct PseudoLabels {
  at::Tensor boxes;       // [M, 7] float32, shifted LiDAR frame
  at::Tensor classes;     // [M] int64 signed (negative = ignored)
  at::Tensor scores;      // [M] float32
};

// Keeps the boxes (and their classes and scores) selected by `keep` ([M] bool).
void select_boxes(Frame& frame, const at::Tensor& keep);
// Keeps the points selected by `keep` ([N] bool).
void select_points(Frame& frame, const at::Tensor& keep);
// Empty [0, 7] / [0] label tensors with the right dtypes.
void clear_boxes(Frame& frame);

}  // namespace stal3d::data
