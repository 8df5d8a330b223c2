#pragma once
#include <ATen/core/Tensor.h>

namespace stal3d::ops {

// Pairwise IoU of boxes [N, 7] and [M, 7] = (x, y, z, dx, dy, dz, heading) -> [N, M] in the boxes'
// dtype. Both inputs share a dtype (float32 or float64); empty inputs give empty results.

// Rotated bird's-eye-view IoU (exact polygon intersection of the two rotated rectangles).
//   at::Tensor iou = stal3d::ops::boxes_iou_bev(pred_boxes, gt_boxes);
at::Tensor boxes_iou_bev(const at::Tensor& boxes_a, const at::Tensor& boxes_b);

// 3-D IoU: rotated BEV overlap times the z-interval overlap, over the union volume.
at::Tensor boxes_iou_3d(const at::Tensor& boxes_a, const at::Tensor& boxes_b);

// Axis-aligned BEV IoU after snapping each heading to the nearest multiple of pi/2 (dx and dy swap
// when |heading| is nearer pi/2): the similarity of OpenPCDet's anchor target assigner.
at::Tensor boxes_iou_bev_nearest(const at::Tensor& boxes_a, const at::Tensor& boxes_b);

}  // namespace stal3d::ops
