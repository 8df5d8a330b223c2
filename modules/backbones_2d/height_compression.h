#pragma once
// HeightCompression (OpenPCDet map_to_bev): the sparse backbone's output densified to
// [B, C, D, H, W] and folded into BEV channels [B, C * D, H, W] with channel index c * D + d.

#include <ATen/core/Tensor.h>

#include "stal3d/modules/sparse/sparse_tensor.h"

namespace stal3d::nn {

// Number of BEV channels for `channels` sparse features over `depth` z cells.
inline int64_t height_compression_channels(int64_t channels, int64_t depth) { return channels * depth; }

//   at::Tensor bev = height_compression(backbone->forward(voxels));   // [B, 256, 188, 188]
at::Tensor height_compression(const SparseTensor& encoded);

}  // namespace stal3d::nn
