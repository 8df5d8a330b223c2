#pragma once
#include <ATen/core/Tensor.h>

#include <cstdint>

namespace stal3d::ops {

// Furthest point sampling (PointNet++; OpenPCDet's pointnet2 `furthest_point_sample`).
// xyz: [B, N, 3] float32 / float64. Returns [B, npoint] int64 indices into each cloud's N points:
// the first pick is point 0, each later pick is the point whose distance to the nearest point
// picked so far is largest (squared Euclidean distance; ties go to the lowest index, as the CUDA
// reduction does). 0 <= npoint <= N: a caller that wants more picks than points repeats them
// (PV-RCNN's keypoint sampling does).
//   at::Tensor keypoint_index = stal3d::ops::furthest_point_sample(points.unsqueeze(0), 2048)[0];
at::Tensor furthest_point_sample(const at::Tensor& xyz, int64_t npoint);

}  // namespace stal3d::ops
