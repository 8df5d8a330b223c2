#pragma once
// The losses of the anchor head as stateless functions (OpenPCDet pcdet/utils/loss_utils.py), each
// returning the unreduced, weighted loss so callers choose the normalisation.

#include <ATen/core/Tensor.h>

namespace stal3d::nn {

// Sigmoid focal loss: alpha_t * p_t'^gamma * BCE(x, y), with alpha_t = alpha y + (1 - alpha)(1 - y),
// p_t' = y (1 - p) + (1 - y) p and the stable BCE max(x, 0) - x y + log(1 + exp(-|x|)).
// logits, targets [B, N, C]; weights [B, N] (broadcast over C). Returns [B, N, C].
at::Tensor sigmoid_focal_loss(const at::Tensor& logits, const at::Tensor& targets, const at::Tensor& weights,
                              double alpha = 0.25, double gamma = 2.0);

// Smooth-L1 with beta (0.5 d^2 / beta below beta, |d| - 0.5 beta above), times per-component
// `code_weights` [C] and per-anchor `weights` [B, N]; NaN targets contribute nothing.
// preds, targets [B, N, C]. Returns [B, N, C].
at::Tensor weighted_smooth_l1(const at::Tensor& preds, const at::Tensor& targets, const at::Tensor& weights,
                              const at::Tensor& code_weights, double beta = 1.0 / 9.0);

// Softmax cross-entropy over the last dim with integer targets [B, N], times weights [B, N].
// Returns [B, N].
at::Tensor weighted_cross_entropy(const at::Tensor& logits, const at::Tensor& targets, const at::Tensor& weights);

}  // namespace stal3d::nn
