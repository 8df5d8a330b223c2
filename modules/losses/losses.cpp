#include "stal3d/modules/losses/losses.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace stal3d::nn {

at::Tensor sigmoid_focal_loss(const at::Tensor& logits, const at::Tensor& targets, const at::Tensor& weights,
                              double alpha, double gamma) {
  TORCH_CHECK(logits.sizes() == targets.sizes(), "sigmoid_focal_loss: logits ", logits.sizes(), " and targets ",
              targets.sizes(), " differ");
  const at::Tensor p = at::sigmoid(logits);
  const at::Tensor alpha_t = targets * alpha + (1 - targets) * (1 - alpha);
  const at::Tensor pt = targets * (1 - p) + (1 - targets) * p;
  const at::Tensor bce = at::clamp_min(logits, 0) - logits * targets + at::log1p(at::exp(-at::abs(logits)));
  return alpha_t * at::pow(pt, gamma) * bce * weights.unsqueeze(-1);
}

at::Tensor weighted_smooth_l1(const at::Tensor& preds, const at::Tensor& targets, const at::Tensor& weights,
                              const at::Tensor& code_weights, double beta) {
  TORCH_CHECK(preds.sizes() == targets.sizes(), "weighted_smooth_l1: preds ", preds.sizes(), " and targets ",
              targets.sizes(), " differ");
  const at::Tensor clean = at::where(at::isnan(targets), preds, targets);  // NaN targets: zero difference
  const at::Tensor d = at::abs(preds - clean);
  const at::Tensor loss = at::where(d < beta, 0.5 * d * d / beta, d - 0.5 * beta);
  return loss * code_weights * weights.unsqueeze(-1);
}

at::Tensor weighted_cross_entropy(const at::Tensor& logits, const at::Tensor& targets, const at::Tensor& weights) {
  const at::Tensor logp = at::log_softmax(logits, -1);
  return -logp.gather(-1, targets.unsqueeze(-1)).squeeze(-1) * weights;
}

}  // namespace stal3d::nn
