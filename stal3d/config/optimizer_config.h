#pragma once
// A stage's optimizer block ("optim" in an experiment config): Adam with decoupled weight decay on
// a one-cycle learning-rate and beta1 curve, and gradient clipping. The trainers' AdamOneCycle
// runs it (trainers/optim/one_cycle.h, where it is also named OneCycleOptions).

#include <array>
#include <cstdint>

namespace stal3d::config {

struct OptimizerConfig {
  double lr_max = 0.003;
  double div_factor = 10.0;
  double pct_start = 0.4;
  std::array<double, 2> moms{0.95, 0.85};
  double beta2 = 0.99;
  double weight_decay = 0.01;
  double grad_norm_clip = 10.0;  // global L2 norm; <= 0 disables
  int64_t total_steps = 1;       // set by the trainer from the stage's length
};

}  // namespace stal3d::config
