#pragma once
// BatchNorm1d (+ optional ReLU) on the active-site features of a SparseTensor, OpenPCDet's norm_fn
// for the sparse backbone (eps 1e-3, momentum 0.01 by default).

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

#include <utility>

#include "stal3d/modules/sparse/sparse_tensor.h"

namespace stal3d::nn {

struct SparseBatchNormOptions {
  /* implicit */ SparseBatchNormOptions(int64_t num_features) : num_features_(num_features) {}
  TORCH_ARG(int64_t, num_features);
  TORCH_ARG(double, eps) = 1e-3;
  TORCH_ARG(double, momentum) = 0.01;
  TORCH_ARG(bool, relu) = true;
};

//   SparseBatchNorm bn(SparseBatchNormOptions(16));   // BN + ReLU
class SparseBatchNormImpl : public torch::nn::Cloneable<SparseBatchNormImpl> {
 public:
  explicit SparseBatchNormImpl(SparseBatchNormOptions options) : options(options) { reset(); }
  void reset() override;
  void pretty_print(std::ostream& stream) const override;
  SparseTensor forward(const SparseTensor& input);
  // The eval-mode transform as y = x * scale + shift per channel (scale = weight / sqrt(var + eps),
  // shift = bias - mean * scale), to fold into the preceding layer.
  std::pair<at::Tensor, at::Tensor> eval_affine() const;

  SparseBatchNormOptions options;
  // BatchNorm1d's parameters and buffers under its names, so state-dict keys read like
  // OpenPCDet's "<block>.1.weight", "<block>.1.running_mean", ...
  at::Tensor weight, bias, running_mean, running_var, num_batches_tracked;
};
TORCH_MODULE(SparseBatchNorm);

}  // namespace stal3d::nn
