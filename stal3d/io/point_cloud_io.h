#pragma once
#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>

namespace stal3d::io {

// Reads a raw little-endian float32 point file (KITTI velodyne layout) of `num_features` columns
// into a [N, num_features] float32 tensor. Errors name the file and what was wrong (missing,
// size not a multiple of the point stride, non-finite coordinates).
at::Tensor load_points_bin(const std::string& path, int64_t num_features = 4);

}  // namespace stal3d::io
