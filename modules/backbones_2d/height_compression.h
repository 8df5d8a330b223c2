#pragma once
// HeightCompression (OpenPCDet map_to_bev): the sparse backbone's output densified to
// [B, C, D, H, W] and folded into BEV channels [B, C * D, H, W] with channel index c * D + d.

#include <ATen/core/Tensor.h>
#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

#include "stal3d/modules/sparse/sparse_tensor.h"

namespace stal3d::nn {

// Number of BEV channels for `channels` sparse features over `depth` z cells.
inline int64_t height_compression_channels(int64_t channels, int64_t depth) { return channels * depth; }

//   at::Tensor bev = height_compression(backbone->forward(voxels));   // [B, 256, 188, 188]
at::Tensor height_compression(const SparseTensor& encoded);

struct HeightCompressionOptions {
  HeightCompressionOptions(int64_t channels, int64_t depth) : channels_(channels), depth_(depth) {}
  TORCH_ARG(int64_t, channels);  // sparse feature channels
  TORCH_ARG(int64_t, depth);     // z cells of the sparse output
};

// The module form, which checks its input and reports the BEV channel count downstream.
//   HeightCompression map_to_bev(HeightCompressionOptions(128, 2));   // 256 BEV channels
class HeightCompressionImpl : public torch::nn::Cloneable<HeightCompressionImpl> {
 public:
  explicit HeightCompressionImpl(HeightCompressionOptions options) : options(options) { reset(); }
  void reset() override {}
  at::Tensor forward(const SparseTensor& encoded);
  int64_t output_channels() const { return height_compression_channels(options.channels(), options.depth()); }

  HeightCompressionOptions options;
};
TORCH_MODULE(HeightCompression);

}  // namespace stal3d::nn
