#include "stal3d/modules/backbones_2d/base_bev_backbone.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/padding.h>

#include <cmath>
#include <numeric>

namespace stal3d::nn {
namespace {

torch::nn::BatchNorm2d bn2d(int64_t c) {
  return torch::nn::BatchNorm2d(torch::nn::BatchNorm2dOptions(c).eps(1e-3).momentum(0.01));
}

}  // namespace

void BaseBEVBackboneImpl::reset() {
  const auto& o = options;
  const size_t levels = o.layer_nums().size();
  TORCH_CHECK(levels > 0 && o.layer_strides().size() == levels && o.num_filters().size() == levels,
              "BaseBEVBackboneOptions: layer_nums, layer_strides and num_filters must have the same non-zero length");
  TORCH_CHECK(o.upsample_strides().size() == o.num_upsample_filters().size() &&
                  (o.upsample_strides().empty() || o.upsample_strides().size() == levels),
              "BaseBEVBackboneOptions: upsample_strides and num_upsample_filters must both have one entry per level");
  blocks = register_module("blocks", torch::nn::ModuleList());
  deblocks = register_module("deblocks", torch::nn::ModuleList());
  int64_t in = o.input_channels();
  for (size_t i = 0; i < levels; ++i) {
    const int64_t f = o.num_filters()[i];
    torch::nn::Sequential block;
    block->push_back(torch::nn::ZeroPad2d(torch::nn::ZeroPad2dOptions(1)));
    block->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(in, f, 3).stride(o.layer_strides()[i]).bias(false)));
    block->push_back(bn2d(f));
    block->push_back(torch::nn::ReLU());
    for (int64_t k = 0; k < o.layer_nums()[i]; ++k) {
      block->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(f, f, 3).padding(1).bias(false)));
      block->push_back(bn2d(f));
      block->push_back(torch::nn::ReLU());
    }
    blocks->push_back(block);
    if (!o.upsample_strides().empty()) {
      const double s = o.upsample_strides()[i];
      const int64_t uf = o.num_upsample_filters()[i];
      torch::nn::Sequential deblock;
      if (s >= 1) {
        const int64_t k = static_cast<int64_t>(std::lround(s));
        deblock->push_back(torch::nn::ConvTranspose2d(torch::nn::ConvTranspose2dOptions(f, uf, k).stride(k).bias(false)));
      } else {
        const int64_t k = static_cast<int64_t>(std::lround(1.0 / s));
        deblock->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(f, uf, k).stride(k).bias(false)));
      }
      deblock->push_back(bn2d(uf));
      deblock->push_back(torch::nn::ReLU());
      deblocks->push_back(deblock);
    }
    in = f;
  }
}

int64_t BaseBEVBackboneImpl::output_channels() const {
  const auto& up = options.num_upsample_filters();
  if (up.empty()) return options.num_filters().back();
  return std::accumulate(up.begin(), up.end(), int64_t{0});
}

at::Tensor BaseBEVBackboneImpl::forward(const at::Tensor& spatial_features) {
  TORCH_CHECK(spatial_features.dim() == 4 && spatial_features.size(1) == options.input_channels(),
              "BaseBEVBackbone: expected [B, ", options.input_channels(), ", H, W], got ", spatial_features.sizes());
  std::vector<at::Tensor> ups;
  at::Tensor x = spatial_features;
  for (size_t i = 0; i < blocks->size(); ++i) {
    x = blocks[i]->as<torch::nn::Sequential>()->forward(x);
    if (deblocks->size() > 0) ups.push_back(deblocks[i]->as<torch::nn::Sequential>()->forward(x));
  }
  if (ups.empty()) return x;
  return ups.size() == 1 ? ups[0] : at::cat(ups, 1);
}

}  // namespace stal3d::nn
