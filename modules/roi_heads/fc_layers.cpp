#include "stal3d/modules/roi_heads/fc_layers.h"

#include <ATen/ATen.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/dropout.h>
#include <torch/utils.h>

namespace stal3d::nn {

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

void init_conv1d_xavier(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (auto& m : module.modules(false)) {
    if (auto* conv = m->as<torch::nn::Conv1dImpl>()) {
      torch::nn::init::xavier_normal_(conv->weight);
      if (conv->bias.defined()) conv->bias.zero_();
    }
  }
}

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

}  // namespace stal3d::nn
