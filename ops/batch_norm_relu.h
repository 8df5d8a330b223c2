#pragma once
// Training-mode BatchNorm over the rows of a [N, C] feature matrix, optionally followed by ReLU, as
// one op with its own backward: the sparse backbone's norm layers, where ATen's batch_norm + relu_
// and their backwards made seven passes over every layer's features and these make four.
#include <ATen/core/Tensor.h>

#include <array>
#include <tuple>

namespace stal3d::ops {

// Y = max((X - mean) / sqrt(var + eps) * weight + bias, 0) (no max without `relu`), with the batch
// mean and biased variance of each column. Returns (Y, mean, var); mean and var are [C] in the
// features' dtype (running statistics are the caller's: var is biased, scale it by N / (N - 1) for
// the unbiased estimate BatchNorm keeps). N must be at least 2. Differentiable in features, weight
// and bias (autograd kernel registered for the op).
std::tuple<at::Tensor, at::Tensor, at::Tensor> batch_norm_relu(const at::Tensor& features, const at::Tensor& weight,
                                                               const at::Tensor& bias, double eps, bool relu);

// Gradients of batch_norm_relu from its saved input, output and statistics: (grad_features,
// grad_weight, grad_bias); an entry is undefined when its flag in `output_mask` is false.
std::tuple<at::Tensor, at::Tensor, at::Tensor> batch_norm_relu_backward(
    const at::Tensor& grad_out, const at::Tensor& features, const at::Tensor& output, const at::Tensor& weight,
    const at::Tensor& mean, const at::Tensor& var, double eps, bool relu, std::array<bool, 3> output_mask);

}  // namespace stal3d::ops
