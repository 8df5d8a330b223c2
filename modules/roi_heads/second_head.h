#pragma once
// SECONDHead, the IoU second stage of SECOND-IoU: ROI grid pooling on the detached BEV
// map, a shared Conv1d stack and an IoU branch predicting one IoU logit per ROI; trained with BCE on
// the raw 3-D IoU of sampled ROIs. It does not refine boxes.

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include <vector>

#include "stal3d/modules/roi_heads/proposal_layer.h"
#include "stal3d/modules/roi_heads/roi_grid_pool.h"
#include "stal3d/modules/roi_heads/roi_sampler.h"

namespace stal3d::nn {

struct SECONDHeadOptions {
  SECONDHeadOptions(int64_t input_channels, RoiGridPoolOptions pool) : input_channels_(input_channels), pool_(std::move(pool)) {}
  TORCH_ARG(int64_t, input_channels);
  TORCH_ARG(RoiGridPoolOptions, pool);
  TORCH_ARG(std::vector<int64_t>, shared_fc) = std::vector<int64_t>{256, 256};
  TORCH_ARG(std::vector<int64_t>, iou_fc) = std::vector<int64_t>{256, 256};
  TORCH_ARG(double, dropout) = 0.3;
  TORCH_ARG(ProposalOptions, train_proposals) = nn::train_proposals();
  TORCH_ARG(ProposalOptions, test_proposals) = nn::test_proposals();
  TORCH_ARG(RoiSamplerOptions, sampler) = RoiSamplerOptions{};
};

//   SECONDHead head(SECONDHeadOptions(512, pool));
class SECONDHeadImpl : public torch::nn::Cloneable<SECONDHeadImpl> {
 public:
  explicit SECONDHeadImpl(SECONDHeadOptions options) : options(std::move(options)) { reset(); }
  void reset() override;

  // IoU logits [B, K] for rois [B, K, 7] on features [B, C, H, W].
  // Dropout (training) draws from `generator`, LibTorch's global generator when none is given.
  at::Tensor forward(const at::Tensor& spatial_features_2d, const at::Tensor& rois,
                     const c10::optional<at::Generator>& generator = c10::nullopt);

  // BCE-with-logits on the sampled ROIs' raw IoU targets, averaged over the batch's valid ROIs;
  // per sample [B], the share of that average its ROIs carry (the batch's loss is the sum).
  at::Tensor sample_loss(const at::Tensor& iou_logits, const SampledRois& sampled) const;

  SECONDHeadOptions options;
  torch::nn::Sequential shared_fc_layer{nullptr}, iou_layers{nullptr};
};
TORCH_MODULE(SECONDHead);

}  // namespace stal3d::nn
