#pragma once
// BaseBEVBackbone (OpenPCDet backbones_2d/base_bev_backbone.py): per level a strided 3x3 conv
// (after ZeroPad2d(1)) and `layer_nums[i]` 3x3 convs, each with BatchNorm2d(eps 1e-3, momentum 0.01)
// and ReLU, then an upsampling "deblock" (ConvTranspose2d for stride >= 1, strided Conv2d below 1)
// per level; the deblock outputs are concatenated into `spatial_features_2d`. Child names follow
// OpenPCDet's state dict (blocks.0.1.weight, deblocks.1.0.weight, ...).

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/pimpl.h>

#include <vector>

namespace stal3d::nn {

struct BaseBEVBackboneOptions {
  /* implicit */ BaseBEVBackboneOptions(int64_t input_channels) : input_channels_(input_channels) {}
  TORCH_ARG(int64_t, input_channels);
  TORCH_ARG(std::vector<int64_t>, layer_nums) = std::vector<int64_t>{5, 5};
  TORCH_ARG(std::vector<int64_t>, layer_strides) = std::vector<int64_t>{1, 2};
  TORCH_ARG(std::vector<int64_t>, num_filters) = std::vector<int64_t>{128, 256};
  TORCH_ARG(std::vector<double>, upsample_strides) = std::vector<double>{1, 2};
  TORCH_ARG(std::vector<int64_t>, num_upsample_filters) = std::vector<int64_t>{256, 256};
};

// The channels of the concatenated BEV map: the sum of the upsampling filters, or the last level's
// filters without upsampling.
int64_t bev_output_channels(const std::vector<int64_t>& num_filters, const std::vector<int64_t>& num_upsample_filters);

//   BaseBEVBackbone bev(BaseBEVBackboneOptions(256));   // [B, 256, 188, 188] -> [B, 512, 188, 188]
class BaseBEVBackboneImpl : public torch::nn::Cloneable<BaseBEVBackboneImpl> {
 public:
  explicit BaseBEVBackboneImpl(BaseBEVBackboneOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  // Under BF16 autocast (precision.h) the layers run in BF16 and the map comes out as FP32.
  at::Tensor forward(const at::Tensor& spatial_features);

  // Channels of spatial_features_2d (the sum of the upsample filters).
  int64_t output_channels() const;

  BaseBEVBackboneOptions options;
  torch::nn::ModuleList blocks{nullptr}, deblocks{nullptr};
};
TORCH_MODULE(BaseBEVBackbone);

}  // namespace stal3d::nn
