#include "stal3d/modules/sparse/sparse_batch_norm.h"

#include <ATen/ATen.h>

#include <c10/util/Exception.h>
#include <torch/utils.h>

#include "stal3d/ops/batch_norm_relu.h"

#include <ostream>

namespace stal3d::nn {

void SparseBatchNormImpl::reset() {
  const int64_t c = options.num_features();
  TORCH_CHECK(c > 0, "SparseBatchNormOptions: num_features must be positive, got ", c);
  weight = register_parameter("weight", at::ones({c}));
  bias = register_parameter("bias", at::zeros({c}));
  running_mean = register_buffer("running_mean", at::zeros({c}));
  running_var = register_buffer("running_var", at::ones({c}));
  num_batches_tracked = register_buffer("num_batches_tracked", at::zeros({}, at::kLong));
}

void SparseBatchNormImpl::pretty_print(std::ostream& stream) const {
  stream << "stal3d::nn::SparseBatchNorm(" << options.num_features() << ", eps=" << options.eps()
         << ", momentum=" << options.momentum() << (options.relu() ? ", relu" : "") << ")";
}

std::pair<at::Tensor, at::Tensor> SparseBatchNormImpl::eval_affine() const {
  const at::Tensor scale = weight * at::rsqrt(running_var + options.eps());
  return {scale, bias - running_mean * scale};
}

SparseTensor SparseBatchNormImpl::forward(const SparseTensor& input) {
  TORCH_CHECK(input.channels() == options.num_features(), "SparseBatchNorm: input has ", input.channels(),
              " channels, expected ", options.num_features());
  if (!is_training()) {
    at::Tensor f = at::batch_norm(input.features, weight, bias, running_mean, running_var, false,
                                  options.momentum(), options.eps(), /*cudnn_enabled=*/false);
    if (options.relu()) f.relu_();
    return input.with_features(f);
  }
  // Batch statistics, normalisation and ReLU in one op with its own backward (four passes over the
  // features where batch_norm + relu_ and their backwards made seven).
  auto [f, mean, var] = ops::batch_norm_relu(input.features, weight, bias, options.eps(), options.relu());
  {
    torch::NoGradGuard no_grad;
    const double n = static_cast<double>(input.features.size(0));
    const double m = options.momentum();
    running_mean.mul_(1 - m).add_(mean, m);
    running_var.mul_(1 - m).add_(var, m * n / (n - 1));  // BatchNorm keeps the unbiased variance
    num_batches_tracked.add_(1);
  }
  return input.with_features(f);
}

}  // namespace stal3d::nn
