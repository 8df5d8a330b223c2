#include "stal3d/trainers/optim/one_cycle.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/utils.h>

#include <cmath>

namespace stal3d::trainers {

double annealing_cos(double start, double end, double pct) {
  return end + (start - end) / 2.0 * (std::cos(M_PI * pct) + 1.0);
}

OneCycleSchedule::OneCycleSchedule(const OneCycleOptions& options) : o_(options) {
  TORCH_CHECK(o_.total_steps > 0, "one-cycle: total_steps must be positive, got ", o_.total_steps);
  TORCH_CHECK(o_.pct_start > 0 && o_.pct_start < 1, "one-cycle: pct_start must lie in (0, 1), got ", o_.pct_start);
  TORCH_CHECK(o_.lr_max > 0 && o_.div_factor > 0, "one-cycle: lr_max and div_factor must be positive");
  boundary_ = static_cast<int64_t>(o_.pct_start * static_cast<double>(o_.total_steps));
}

double OneCycleSchedule::lr(int64_t step) const {
  const double low = o_.lr_max / o_.div_factor;
  if (step < boundary_) return annealing_cos(low, o_.lr_max, static_cast<double>(step) / boundary_);
  const double span = static_cast<double>(o_.total_steps - boundary_);
  return annealing_cos(o_.lr_max, low / 1e4, static_cast<double>(step - boundary_) / span);
}

double OneCycleSchedule::beta1(int64_t step) const {
  if (step < boundary_) return annealing_cos(o_.moms[0], o_.moms[1], static_cast<double>(step) / boundary_);
  const double span = static_cast<double>(o_.total_steps - boundary_);
  return annealing_cos(o_.moms[1], o_.moms[0], static_cast<double>(step - boundary_) / span);
}

AdamOneCycle::AdamOneCycle(std::vector<at::Tensor> parameters, const OneCycleOptions& options)
    : params_(std::move(parameters)), options_(options), schedule_(options) {
  adam_ = std::make_unique<torch::optim::Adam>(
      params_, torch::optim::AdamOptions(schedule_.lr(0)).betas({schedule_.beta1(0), options_.beta2}).weight_decay(0));
}

double AdamOneCycle::step(int64_t step) {
  double norm = 0;
  if (options_.grad_norm_clip > 0) {
    norm = torch::nn::utils::clip_grad_norm_(params_, options_.grad_norm_clip);
  }
  const double lr = schedule_.lr(step);
  for (auto& group : adam_->param_groups()) {
    auto& o = static_cast<torch::optim::AdamOptions&>(group.options());
    o.lr(lr);
    o.betas({schedule_.beta1(step), options_.beta2});
  }
  {
    torch::NoGradGuard no_grad;
    // Only what this step trains decays (as Adam itself skips them, and AdamW does): a module that
    // is in the list but unused in this stage (the domain classifier in Stage I) keeps its
    // weights, so Stage II starts from the same ones whether Stage I ran in this process or not.
    for (auto& p : params_)
      if (p.grad().defined()) p.mul_(1.0 - lr * options_.weight_decay);
  }
  adam_->step();
  return norm;
}

void AdamOneCycle::zero_grad() { adam_->zero_grad(); }

}  // namespace stal3d::trainers
