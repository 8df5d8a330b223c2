#pragma once
// Per-location domain classifier on the BEV map (STAL3D's discriminator behind the GRL): a stack of
// Conv2d + ReLU layers down to one logit per location, "same" padding so the logit map keeps the
// feature map's H x W. No BatchNorm: batch statistics would mix the two domains the classifier is
// meant to tell apart (and leak the batch's domain composition into every logit).

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include <vector>

namespace stal3d::nn {

struct DomainClassifierOptions {
  /* implicit */ DomainClassifierOptions(int64_t in_channels) : in_channels_(in_channels) {}
  TORCH_ARG(int64_t, in_channels);
  // Output channels of the hidden layers (each followed by ReLU); may be empty (a linear probe).
  TORCH_ARG(std::vector<int64_t>, hidden_channels) = std::vector<int64_t>{256, 128};
  // One odd kernel size per conv: hidden_channels.size() + 1 entries, the last for the logit conv.
  TORCH_ARG(std::vector<int64_t>, kernel_sizes) = std::vector<int64_t>{3, 1, 1};
};

// Throws naming the field unless the sizes are consistent (positive channels, odd kernels, one
// kernel per conv).
void validate(const DomainClassifierOptions& options);

//   DomainClassifier d(DomainClassifierOptions(512));
//   at::Tensor logits = d->forward(grl->forward(spatial_features_2d));   // [B, 1, H, W]
class DomainClassifierImpl : public torch::nn::Cloneable<DomainClassifierImpl> {
 public:
  explicit DomainClassifierImpl(DomainClassifierOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  at::Tensor forward(const at::Tensor& features);

  DomainClassifierOptions options;
  torch::nn::Sequential layers{nullptr};
};
TORCH_MODULE(DomainClassifier);

}  // namespace stal3d::nn
