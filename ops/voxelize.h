#pragma once
#include <ATen/core/Tensor.h>
#include <c10/util/ArrayRef.h>

#include <array>
#include <cstdint>
#include <tuple>

namespace stal3d::ops {

// Hard voxelization with spconv/OpenPCDet first-come semantics: points are visited in array order,
// coordinates are floor((p - range_min) / voxel_size) per axis, points outside the grid are dropped,
// voxels are numbered in order of first appearance, a new voxel beyond `max_voxels` drops its points,
// and a voxel keeps its first `max_points_per_voxel` points.
//   points            [N, C] float32/float64, C >= 3, columns (x, y, z, features...)
//   voxel_size        (vx, vy, vz)
//   point_cloud_range (x_min, y_min, z_min, x_max, y_max, z_max)
// Returns voxels [V, P, C] (unused slots zero), coords [V, 3] int32 in (z, y, x) order and
// num_points [V] int32.
//   auto [voxels, coords, num] = stal3d::ops::voxelize(points, {0.05, 0.05, 0.1},
//                                                      {0, -40, -3, 70.4, 40, 1}, 5, 40000);
std::tuple<at::Tensor, at::Tensor, at::Tensor> voxelize(const at::Tensor& points,
                                                        c10::ArrayRef<double> voxel_size,
                                                        c10::ArrayRef<double> point_cloud_range,
                                                        int64_t max_points_per_voxel,
                                                        int64_t max_voxels);

// Mean of the filled slots of each voxel: sum over the P slots / max(num_points, 1) -> [V, C].
at::Tensor mean_vfe(const at::Tensor& voxels, const at::Tensor& num_points);

// Grid size (x, y, z) = round((range_max - range_min) / voxel_size), as spconv computes it.
std::array<int64_t, 3> voxel_grid_size(c10::ArrayRef<double> voxel_size,
                                       c10::ArrayRef<double> point_cloud_range);

}  // namespace stal3d::ops
