#pragma once
// OpenPCDet's adam_onecycle (fastai one-cycle): over total_steps iterations, the LR is
// cosine-annealed from lr_max / div_factor up to lr_max during the first int(pct_start * T) steps,
// then down to lr_max / div_factor / 1e4; Adam's beta1 moves the other way between moms[0] and
// moms[1]. Weight decay is decoupled ("true" weight decay): every parameter is multiplied by
// (1 - lr * wd) before each Adam step, BN and biases included; Adam's own decay is 0.

#include <ATen/core/Tensor.h>
#include <torch/optim/adam.h>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "stal3d/config/optimizer_config.h"

namespace stal3d::trainers {

using OneCycleOptions = config::OptimizerConfig;

// cos annealing from `start` to `end` at fraction `pct`: end + (start - end) / 2 (1 + cos(pi pct)).
double annealing_cos(double start, double end, double pct);

class OneCycleSchedule {
 public:
  explicit OneCycleSchedule(const OneCycleOptions& options);
  double lr(int64_t step) const;
  double beta1(int64_t step) const;

 private:
  OneCycleOptions o_;
  int64_t boundary_;
};

// Adam + decoupled weight decay + one-cycle + gradient-norm clipping, stepped with the global
// iteration index (so a resumed run continues the same curve).
class AdamOneCycle {
 public:
  AdamOneCycle(std::vector<at::Tensor> parameters, const OneCycleOptions& options);

  // Clips the gradients, applies the schedule for `step`, the decoupled decay and the Adam update.
  // Returns the gradient norm before clipping.
  double step(int64_t step);
  void zero_grad();

  torch::optim::Adam& adam() { return *adam_; }
  const OneCycleSchedule& schedule() const { return schedule_; }

 private:
  std::vector<at::Tensor> params_;
  OneCycleOptions options_;
  OneCycleSchedule schedule_;
  std::unique_ptr<torch::optim::Adam> adam_;
};

}  // namespace stal3d::trainers
