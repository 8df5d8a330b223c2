#pragma once
#include <ATen/core/Tensor.h>

#include <cstdint>

namespace stal3d::ops {

// Gathers neighbour features (OpenPCDet's pointnet2_stack `grouping_operation`). features: [N, C]
// float32 / float64, idx: [M, S] int64 rows of features, or -1 for an empty slot (as
// stal3d::ball_query writes for an empty ball). Returns [M, C, S] with out[m][c][s] =
// features[idx[m][s]][c], and 0 where idx is -1. Differentiable in `features`: the backward adds
// each slot's gradient into its row (empty slots get none).
at::Tensor group_points(const at::Tensor& features, const at::Tensor& idx);

// The backward on its own: grad_out [M, C, S] summed into [num_points, C] rows by idx.
at::Tensor group_points_backward(const at::Tensor& grad_out, const at::Tensor& idx, int64_t num_points);

}  // namespace stal3d::ops
