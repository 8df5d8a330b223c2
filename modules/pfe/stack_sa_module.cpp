#include "stal3d/modules/pfe/stack_sa_module.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/utils.h>

#include <memory>
#include <vector>

#include "stal3d/ops/ball_query.h"
#include "stal3d/ops/batch_norm_relu.h"

namespace stal3d::nn {

void validate(const StackSAModuleOptions& o) {
  const size_t scales = o.radii().size();
  TORCH_CHECK(scales > 0, "StackSAModuleOptions: radii must have at least one scale");
  TORCH_CHECK(o.nsamples().size() == scales && o.mlps().size() == scales, "StackSAModuleOptions: radii, nsamples ",
              "and mlps need one entry per scale, got ", scales, ", ", o.nsamples().size(), " and ", o.mlps().size());
  TORCH_CHECK(o.in_channels() >= 0, "StackSAModuleOptions: in_channels must be >= 0, got ", o.in_channels());
  TORCH_CHECK(o.use_xyz() || o.in_channels() > 0,
              "StackSAModuleOptions: with use_xyz false the points need features (in_channels > 0)");
  for (size_t s = 0; s < scales; ++s) {
    TORCH_CHECK(o.radii()[s] > 0, "StackSAModuleOptions: radii[", s, "] must be positive, got ", o.radii()[s]);
    TORCH_CHECK(o.nsamples()[s] > 0, "StackSAModuleOptions: nsamples[", s, "] must be positive, got ",
                o.nsamples()[s]);
    TORCH_CHECK(!o.mlps()[s].empty(), "StackSAModuleOptions: mlps[", s, "] needs at least one layer");
    for (size_t k = 0; k < o.mlps()[s].size(); ++k) {
      TORCH_CHECK(o.mlps()[s][k] > 0, "StackSAModuleOptions: mlps[", s, "][", k, "] must be positive, got ",
                  o.mlps()[s][k]);
    }
  }
}

int64_t output_channels(const StackSAModuleOptions& o) {
  int64_t c = 0;
  for (const auto& mlp : o.mlps()) c += mlp.back();
  return c;
}

void StackSAModuleImpl::reset() {
  validate(options);
  mlps = register_module("mlps", torch::nn::ModuleList());
  for (const auto& widths : options.mlps()) {
    torch::nn::Sequential mlp;
    int64_t in = options.in_channels() + (options.use_xyz() ? 3 : 0);
    for (const int64_t out : widths) {
      torch::nn::Conv2d conv(torch::nn::Conv2dOptions(in, out, 1).bias(false));
      torch::nn::init::kaiming_normal_(conv->weight);  // OpenPCDet's init_weights
      mlp->push_back(conv);
      mlp->push_back(torch::nn::BatchNorm2d(out));
      mlp->push_back(torch::nn::ReLU());
      in = out;
    }
    mlps->push_back(mlp);
  }
}

namespace {

// BatchNorm2d (+ ReLU when `relu`) on rows [R, C] instead of on OpenPCDet's image [1, C, M, S]: the
// same statistics (per channel over every position) and the same update of the running
// statistics. Training runs the fused op of the sparse backbone (four passes over the rows with its
// backward where batch_norm + relu and theirs make seven).
at::Tensor batch_norm_rows(torch::nn::BatchNorm2dImpl& bn, const at::Tensor& x, bool relu) {
  const torch::nn::BatchNormOptions& o = bn.options;
  if (bn.is_training() && o.track_running_stats() && bn.num_batches_tracked.defined() && x.size(0) > 1) {
    bn.num_batches_tracked += 1;
    const double factor = o.momentum() ? *o.momentum() : 1.0 / bn.num_batches_tracked.item<double>();
    auto [y, mean, var] = ops::batch_norm_relu(x, bn.weight, bn.bias, o.eps(), relu);
    torch::NoGradGuard no_grad;
    const double n = static_cast<double>(x.size(0));
    bn.running_mean.mul_(1 - factor).add_(mean, factor);
    bn.running_var.mul_(1 - factor).add_(var, factor * n / (n - 1));  // BatchNorm keeps the unbiased variance
    return y;
  }
  at::Tensor y = at::batch_norm(x, bn.weight, bn.bias, bn.running_mean, bn.running_var,
                                bn.is_training() || !o.track_running_stats(), o.momentum().value_or(0.0), o.eps(),
                                false);
  return relu ? at::relu(y) : y;
}

}  // namespace

at::Tensor StackSAModuleImpl::forward(const at::Tensor& xyz, const at::Tensor& xyz_batch_cnt,
                                      const at::Tensor& new_xyz, const at::Tensor& new_xyz_batch_cnt,
                                      const at::Tensor& features) {
  const bool has_features = options.in_channels() > 0;
  TORCH_CHECK(!has_features || (features.defined() && features.dim() == 2 && features.size(0) == xyz.size(0) &&
                                features.size(1) == options.in_channels()),
              "StackSAModule: features must be [N = ", xyz.size(0), ", ", options.in_channels(), "], got ",
              features.defined() ? features.sizes() : at::IntArrayRef{});
  const int64_t n = xyz.size(0), m = new_xyz.size(0);
  // The points with a zero row N appended: an empty ball (all -1) reads it, as OpenPCDet's grouping
  // gives empty balls zeros.
  const at::Tensor xyz_padded = options.use_xyz() ? at::cat({xyz, at::zeros({1, 3}, xyz.options())}) : at::Tensor();
  std::vector<at::Tensor> outputs;
  for (size_t s = 0; s < options.radii().size(); ++s) {
    const int64_t ns = options.nsamples()[s];
    const at::Tensor idx = ops::ball_query(xyz, xyz_batch_cnt, new_xyz, new_xyz_batch_cnt, options.radii()[s], ns);
    // The neighbours as rows [M * S] of the points, an empty ball's as row N (the zero row).
    const at::Tensor rows = at::where(idx.lt(0), at::full({}, n, idx.options()), idx).view({-1});
    torch::nn::SequentialImpl& mlp = *mlps->ptr<torch::nn::SequentialImpl>(s);
    // The MLP runs on rows [M * S, C] (OpenPCDet runs it on one [1, C, M, S] image: the same
    // per-channel maps and BatchNorm statistics over all groups). Its first 1x1 convolution is
    // linear in the grouped [offsets; features], so its feature part runs on the N points before
    // the gather (N x C x C' multiply-adds instead of M x S x C x C', and C' channels gathered).
    const at::Tensor w = mlp.ptr<torch::nn::Conv2dImpl>(0)->weight;  // [C', (3 +) C, 1, 1]
    const at::Tensor weight = w.view({w.size(0), w.size(1)});
    at::Tensor x;  // [M * S, C']
    if (has_features) {
      const at::Tensor w_features = weight.narrow(1, options.use_xyz() ? 3 : 0, options.in_channels());
      const at::Tensor projected = at::matmul(features, w_features.t());
      x = at::cat({projected, at::zeros({1, projected.size(1)}, projected.options())}).index_select(0, rows);
    }
    if (options.use_xyz()) {
      const at::Tensor centres = new_xyz.unsqueeze(1).expand({m, ns, 3}).reshape({m * ns, 3});
      const at::Tensor offsets =
          (xyz_padded.index_select(0, rows) - centres).masked_fill(rows.eq(n).unsqueeze(1), 0);
      const at::Tensor from_offsets = at::matmul(offsets, weight.narrow(1, 0, 3).t());
      x = x.defined() ? x + from_offsets : from_offsets;
    }
    for (size_t k = 1; k < mlp.size(); ++k) {
      const std::shared_ptr<torch::nn::Module> layer = mlp.ptr(k);
      if (auto* conv = layer->as<torch::nn::Conv2d>()) {
        x = at::matmul(x, conv->weight.view({conv->weight.size(0), conv->weight.size(1)}).t());
      } else if (auto* bn = layer->as<torch::nn::BatchNorm2d>()) {
        const bool relu = k + 1 < mlp.size() && mlp.ptr(k + 1)->as<torch::nn::ReLU>() != nullptr;
        x = batch_norm_rows(*bn, x, relu);
        k += relu ? 1 : 0;
      } else {
        x = at::relu(x);  // the Sequential holds Conv2d, BatchNorm2d and ReLU only (reset)
      }
    }
    outputs.push_back(std::get<0>(x.view({m, ns, x.size(1)}).max(1)));  // [M, C_out]
  }
  return outputs.size() == 1 ? outputs[0] : at::cat(outputs, 1);
}

}  // namespace stal3d::nn
