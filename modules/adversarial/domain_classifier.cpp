#include "stal3d/modules/adversarial/domain_classifier.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/conv.h>

namespace stal3d::nn {

void validate(const DomainClassifierOptions& o) {
  TORCH_CHECK(o.in_channels() > 0, "DomainClassifierOptions: in_channels must be positive, got ", o.in_channels());
  for (size_t i = 0; i < o.hidden_channels().size(); ++i) {
    TORCH_CHECK(o.hidden_channels()[i] > 0, "DomainClassifierOptions: hidden_channels[", i,
                "] must be positive, got ", o.hidden_channels()[i]);
  }
  TORCH_CHECK(o.kernel_sizes().size() == o.hidden_channels().size() + 1, "DomainClassifierOptions: kernel_sizes needs ",
              o.hidden_channels().size() + 1, " entries (one per hidden layer and one for the logit layer), got ",
              o.kernel_sizes().size());
  for (size_t i = 0; i < o.kernel_sizes().size(); ++i) {
    const int64_t k = o.kernel_sizes()[i];
    TORCH_CHECK(k > 0 && k % 2 == 1, "DomainClassifierOptions: kernel_sizes[", i,
                "] must be odd and positive (same padding), got ", k);
  }
}

void DomainClassifierImpl::reset() {
  validate(options);
  layers = register_module("layers", torch::nn::Sequential());
  int64_t in = options.in_channels();
  const auto& hidden = options.hidden_channels();
  for (size_t i = 0; i <= hidden.size(); ++i) {
    const int64_t out = i < hidden.size() ? hidden[i] : 1;
    const int64_t k = options.kernel_sizes()[i];
    layers->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, k).padding(k / 2)));
    if (i < hidden.size()) layers->push_back(torch::nn::ReLU());
    in = out;
  }
}

at::Tensor DomainClassifierImpl::forward(const at::Tensor& features) {
  TORCH_CHECK(features.dim() == 4 && features.size(1) == options.in_channels(), "DomainClassifier: expected [B, ",
              options.in_channels(), ", H, W], got ", features.sizes());
  return layers->forward(features);
}

}  // namespace stal3d::nn
