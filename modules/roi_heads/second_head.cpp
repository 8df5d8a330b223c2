#include "stal3d/modules/roi_heads/second_head.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/modules/conv.h>

#include "stal3d/modules/roi_heads/fc_layers.h"

namespace stal3d::nn {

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
  init_conv1d_xavier(*this);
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
