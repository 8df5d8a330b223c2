#pragma once
// The geometry PV-RCNN's voxel set abstraction works in: keypoints sampled from each frame's raw
// points, voxel centres of a sparse stage in metres, and BEV features read at keypoint positions.

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <vector>

namespace stal3d::nn {

// Keypoints of each frame by furthest point sampling: points [N, 1 + 3 + C] (batch index, x, y, z,
// ...), frames 0..batch_size-1. Returns [batch_size * num_keypoints, 4] (batch index, x, y, z),
// frame by frame. A frame with fewer points than keypoints repeats its picks in order (as
// OpenPCDet does); a frame without points is an error that names it.
at::Tensor sample_keypoints(const at::Tensor& points, int64_t batch_size, int64_t num_keypoints);

// Centres in metres of sparse sites indices [N, 4] int (b, z, y, x) of a stage with stride
// `downsample` over the input voxel grid: ((x, y, z) + 0.5) * voxel_size * downsample + range min.
// Returns [N, 3] float (x, y, z).
at::Tensor voxel_centers(const at::Tensor& indices, int64_t downsample, const std::vector<double>& voxel_size,
                         const std::vector<double>& point_cloud_range);

// Bilinear read of a BEV map [H, W, C] at fractional cell coordinates x [M], y [M] (OpenPCDet's
// bilinear_interpolate_torch: the four corners floor / floor + 1 are clamped to the map, and the
// weights are taken from the clamped corners, so a position past the last cell gets no value from
// outside the map). Returns [M, C]; differentiable in the map.
at::Tensor bilinear_interpolate(const at::Tensor& map_hwc, const at::Tensor& x, const at::Tensor& y);

}  // namespace stal3d::nn
