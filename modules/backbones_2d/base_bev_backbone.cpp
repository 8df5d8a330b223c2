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

#include "stal3d/modules/common/precision.h"

namespace stal3d::nn {
namespace {

torch::nn::BatchNorm2d bn2d(int64_t c) {
  return torch::nn::BatchNorm2d(torch::nn::BatchNorm2dOptions(c).eps(1e-3).momentum(0.01));
}

// A transposed convolution whose kernel equals its stride (no padding) is a 1x1 convolution to
// Cout * k * k channels followed by a pixel shuffle. Under BF16 autocast this form matters: LibTorch
// 1.13 lowers conv2d but leaves conv_transpose2d in FP32, and oneDNN's BF16 1x1 kernel runs it.
at::Tensor upsample_as_conv(const at::Tensor& x, const torch::nn::ConvTranspose2dImpl& deconv) {
  const at::Tensor& w = deconv.weight;  // [Cin, Cout, k, k]
  const int64_t k = w.size(2);
  const int64_t cout = w.size(1);
  const at::Tensor w1 = w.permute({1, 2, 3, 0}).reshape({cout * k * k, w.size(0), 1, 1});
  const at::Tensor y = at::conv2d(x, w1);  // [B, Cout * k * k, H, W], channel = (o, a, b)
  if (k == 1) return y;
  // The pixel shuffle as one permuted copy: at::pixel_shuffle took 3x longer on BF16 here.
  const int64_t b = y.size(0), h = y.size(2), wd = y.size(3);
  return y.view({b, cout, k, k, h, wd}).permute({0, 1, 4, 2, 5, 3}).reshape({b, cout, h * k, wd * k});
}

bool kernel_is_stride(const torch::nn::ConvTranspose2dImpl& deconv) {
  const auto& o = deconv.options;
  const auto* pad = c10::get_if<torch::ExpandingArray<2>>(&o.padding());
  return pad != nullptr && (*pad)->at(0) == 0 && (*pad)->at(1) == 0 && o.kernel_size()->at(0) == o.stride()->at(0) &&
         o.kernel_size()->at(1) == o.stride()->at(1) && o.kernel_size()->at(0) == o.kernel_size()->at(1) &&
         o.output_padding()->at(0) == 0 && o.output_padding()->at(1) == 0 && o.groups() == 1 && !o.bias() &&
         o.dilation()->at(0) == 1 && o.dilation()->at(1) == 1;
}

// One deblock; under BF16 autocast its transposed convolution takes the 1x1 form.
at::Tensor run_deblock(torch::nn::SequentialImpl& deblock, const at::Tensor& x) {
  const auto* deconv = deblock[0]->as<torch::nn::ConvTranspose2dImpl>();
  if (deconv == nullptr || !bf16_autocast_active() || !kernel_is_stride(*deconv)) return deblock.forward(x);
  at::Tensor y = upsample_as_conv(x, *deconv);
  for (auto it = deblock.begin() + 1; it != deblock.end(); ++it) y = it->forward(y);
  return y;
}

// The deblock outputs concatenated into one FP32 map: converting while copying is one pass, where
// at::cat and then .to(kFloat) took 26 ms instead of 4 on the KITTI map here.
at::Tensor concat_as_float(const std::vector<at::Tensor>& ups) {
  int64_t channels = 0;
  for (const at::Tensor& u : ups) channels += u.size(1);
  const at::Tensor& u0 = ups.front();
  at::Tensor out = at::empty({u0.size(0), channels, u0.size(2), u0.size(3)}, u0.options().dtype(at::kFloat));
  int64_t offset = 0;
  for (const at::Tensor& u : ups) {
    out.narrow(1, offset, u.size(1)).copy_(u);
    offset += u.size(1);
  }
  return out;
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

int64_t bev_output_channels(const std::vector<int64_t>& num_filters, const std::vector<int64_t>& num_upsample_filters) {
  if (num_upsample_filters.empty()) return num_filters.back();
  return std::accumulate(num_upsample_filters.begin(), num_upsample_filters.end(), int64_t{0});
}

int64_t BaseBEVBackboneImpl::output_channels() const {
  return bev_output_channels(options.num_filters(), options.num_upsample_filters());
}

at::Tensor BaseBEVBackboneImpl::forward(const at::Tensor& spatial_features) {
  TORCH_CHECK(spatial_features.dim() == 4 && spatial_features.size(1) == options.input_channels(),
              "BaseBEVBackbone: expected [B, ", options.input_channels(), ", H, W], got ", spatial_features.sizes());
  std::vector<at::Tensor> ups;
  at::Tensor x = spatial_features;
  for (size_t i = 0; i < blocks->size(); ++i) {
    x = blocks[i]->as<torch::nn::Sequential>()->forward(x);
    if (deblocks->size() > 0) ups.push_back(run_deblock(*deblocks[i]->as<torch::nn::Sequential>(), x));
  }
  if (ups.empty()) return bf16_autocast_active() ? x.to(at::kFloat) : x;
  // Under BF16 autocast the map leaves the backbone as FP32 (the heads read it in FP32).
  if (bf16_autocast_active()) return concat_as_float(ups);
  return ups.size() == 1 ? ups[0] : at::cat(ups, 1);
}

}  // namespace stal3d::nn
