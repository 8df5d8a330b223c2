#include "stal3d/modules/roi_heads/second_head.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/dropout.h>
#include <torch/utils.h>

namespace stal3d::nn {
namespace {

// Conv1d(k=1) -> BN1d -> ReLU per width, Dropout after the first when `dropout_after_first`;
// OpenPCDet's child order, so state-dict keys match.
void append_fc(torch::nn::Sequential& seq, int64_t in, const std::vector<int64_t>& widths, double dropout,
               bool dropout_after_all_but_last) {
  for (size_t k = 0; k < widths.size(); ++k) {
    seq->push_back(torch::nn::Conv1d(torch::nn::Conv1dOptions(in, widths[k], 1).bias(false)));
    seq->push_back(torch::nn::BatchNorm1d(widths[k]));
    seq->push_back(torch::nn::ReLU());
    const bool add = dropout_after_all_but_last ? k + 1 != widths.size() : k == 0;
    if (add && dropout > 0) seq->push_back(torch::nn::Dropout(dropout));
    in = widths[k];
  }
}

// The layers of `seq` in order; a Dropout layer draws its mask from `generator` (the global one
// when none is given), as torch::dropout does on the CPU: Bernoulli(1 - p) noise scaled by 1 / (1 - p).
at::Tensor run_layers(torch::nn::Sequential& seq, at::Tensor x, const c10::optional<at::Generator>& generator) {
  for (torch::nn::AnyModule& layer : *seq) {
    const auto* dropout = layer.ptr()->as<torch::nn::DropoutImpl>();
    if (dropout == nullptr) {
      x = layer.forward(x);
      continue;
    }
    const double p = dropout->options.p();
    if (!dropout->is_training() || p == 0 || x.numel() == 0) continue;
    at::Tensor noise = at::empty_like(x, at::MemoryFormat::Contiguous);
    noise.bernoulli_(1 - p, generator);
    noise.div_(1 - p);
    x = x * noise;
  }
  return x;
}

}  // namespace

void SECONDHeadImpl::reset() {
  const int64_t g = options.pool().grid_size;
  const int64_t flat = options.input_channels() * g * g;
  torch::nn::Sequential shared;
  append_fc(shared, flat, options.shared_fc(), options.dropout(), /*dropout_after_all_but_last=*/true);
  shared_fc_layer = register_module("shared_fc_layer", shared);
  torch::nn::Sequential iou;
  append_fc(iou, options.shared_fc().back(), options.iou_fc(), options.dropout(), /*dropout_after_all_but_last=*/false);
  iou->push_back(torch::nn::Conv1d(torch::nn::Conv1dOptions(options.iou_fc().back(), 1, 1).bias(true)));
  iou_layers = register_module("iou_layers", iou);
  // xavier-normal weights and zero biases on every Conv1d (OpenPCDet init_weights('xavier')).
  torch::NoGradGuard no_grad;
  for (auto& m : modules(false)) {
    if (auto* conv = m->as<torch::nn::Conv1dImpl>()) {
      torch::nn::init::xavier_normal_(conv->weight);
      if (conv->bias.defined()) conv->bias.zero_();
    }
  }
}

at::Tensor SECONDHeadImpl::forward(const at::Tensor& features, const at::Tensor& rois,
                                   const c10::optional<at::Generator>& generator) {
  const at::Tensor pooled = roi_grid_pool(features, rois, options.pool());  // [B*K, C, g, g]
  const at::Tensor flat = pooled.reshape({pooled.size(0), -1, 1});
  const at::Tensor shared = run_layers(shared_fc_layer, flat, generator);
  return run_layers(iou_layers, shared, generator).reshape({rois.size(0), rois.size(1)});
}

at::Tensor SECONDHeadImpl::sample_loss(const at::Tensor& iou_logits, const SampledRois& sampled) const {
  const at::Tensor mask = sampled.valid & (sampled.iou_targets >= 0);
  const at::Tensor targets = sampled.iou_targets.to(iou_logits.scalar_type());
  const at::Tensor per_roi = at::binary_cross_entropy_with_logits(iou_logits, targets, {}, {}, at::Reduction::None);
  const at::Tensor m = mask.to(iou_logits.scalar_type());
  return (per_roi * m).sum(1) / m.sum().clamp_min(1.0);
}

}  // namespace stal3d::nn
