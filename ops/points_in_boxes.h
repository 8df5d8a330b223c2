#pragma once
#include <ATen/core/Tensor.h>

namespace stal3d::ops {

// Point membership in boxes [M, 7] (roiaware_pool3d semantics: |z - cz| <= dz/2, strictly inside
// in the box's own x and y). points: [N, 3+] (x, y, z, ...), same dtype as boxes.

// [M, N] bool: mask[m][n] is true when point n lies in box m.
at::Tensor points_in_boxes_mask(const at::Tensor& points, const at::Tensor& boxes);

// [N] int64: the index of the first box that contains each point, or -1.
at::Tensor points_in_boxes_index(const at::Tensor& points, const at::Tensor& boxes);

}  // namespace stal3d::ops
