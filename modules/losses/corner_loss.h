#pragma once
// The corner regulariser of two-stage heads (OpenPCDet's get_corner_loss_lidar): smooth-L1 (beta 1)
// of the distance between each predicted corner and the ground truth's, where the ground truth
// also counts with its heading turned by pi (a box pointing backwards has the same corners
// mirrored), averaged over the eight corners.

#include <ATen/core/Tensor.h>

namespace stal3d::nn {

// Corners [N, 8, 3] of boxes [N, 7] (x, y, z, dx, dy, dz, heading); differentiable. Order: the
// bottom face (z - dz/2) from (+dx/2, +dy/2) clockwise seen from above, then the top face.
at::Tensor box_corners_3d(const at::Tensor& boxes);

// [N] per-box loss for predicted and ground-truth boxes [N, 7].
at::Tensor corner_loss(const at::Tensor& pred_boxes, const at::Tensor& gt_boxes);

}  // namespace stal3d::nn
