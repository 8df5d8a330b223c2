#pragma once
#include <ATen/core/Tensor.h>

#include <cstdint>

namespace stal3d::ops {

// Greedy rotated NMS with OpenPCDet's semantics: boxes are ranked by descending score (ties keep
// input order), only the first `pre_max_size` are considered (<= 0: all), a box is suppressed when
// its rotated BEV IoU with an already kept box is strictly greater than `iou_threshold`, and at most
// `post_max_size` boxes are kept (<= 0: all).
// Returns the kept indices into `boxes` (int64, in descending score order).
//   at::Tensor keep = stal3d::ops::nms_rotated(boxes, scores, 0.7, 1024, 100);
at::Tensor nms_rotated(const at::Tensor& boxes, const at::Tensor& scores, double iou_threshold,
                       int64_t pre_max_size = -1, int64_t post_max_size = -1);

}  // namespace stal3d::ops
