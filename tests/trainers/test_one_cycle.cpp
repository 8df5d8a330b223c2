// The one-cycle schedule and AdamOneCycle against the formulas of OpenPCDet's adam_onecycle.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "stal3d/trainers/optim/one_cycle.h"
#include "support.h"

namespace stal3d::test {
namespace {

using trainers::OneCycleOptions;
using trainers::OneCycleSchedule;

double cos_anneal(double a, double b, double pct) { return b + (a - b) / 2 * (1 + std::cos(M_PI * pct)); }

TEST(OneCycle, LearningRateAndMomentumCurves) {
  OneCycleOptions o;
  o.lr_max = 0.0015;
  o.total_steps = 1000;
  const OneCycleSchedule s(o);
  const double low = 0.0015 / 10;
  EXPECT_DOUBLE_EQ(s.lr(0), low);
  EXPECT_DOUBLE_EQ(s.beta1(0), 0.95);
  EXPECT_NEAR(s.lr(200), cos_anneal(low, 0.0015, 0.5), 1e-15);
  EXPECT_NEAR(s.lr(200), (low + 0.0015) / 2, 1e-15);
  EXPECT_NEAR(s.beta1(200), 0.90, 1e-12);
  // Peak at int(0.4 T), then down to low / 1e4 at the end.
  EXPECT_DOUBLE_EQ(s.lr(400), 0.0015);
  EXPECT_DOUBLE_EQ(s.beta1(400), 0.85);
  EXPECT_NEAR(s.lr(700), cos_anneal(0.0015, low / 1e4, 0.5), 1e-15);
  EXPECT_NEAR(s.lr(1000), low / 1e4, 1e-15);
  EXPECT_NEAR(s.beta1(1000), 0.95, 1e-12);
  for (int64_t i = 1; i < 400; ++i) EXPECT_GT(s.lr(i), s.lr(i - 1));
  for (int64_t i = 401; i <= 1000; ++i) EXPECT_LT(s.lr(i), s.lr(i - 1));
  STAL3D_EXPECT_THROWS_WITH(OneCycleSchedule(OneCycleOptions{0.1, 10, 1.5}), "pct_start must lie in (0, 1)");
}

// Peak LR 0.01 over 10 steps (step 0 at 0.001), decoupled weight decay 0.5.
OneCycleOptions decay_options() {
  OneCycleOptions o;
  o.lr_max = 0.01;
  o.total_steps = 10;
  o.weight_decay = 0.5;
  return o;
}

TEST(OneCycle, DecoupledWeightDecayAndClipping) {
  const OneCycleOptions o = decay_options();
  at::Tensor w = at::full({3}, 2.0, at::kDouble).requires_grad_(true);
  trainers::AdamOneCycle opt({w}, o);
  // Zero gradient: Adam moves nothing, so only the decay (1 - lr wd) acts, exactly.
  w.mutable_grad() = at::zeros({3}, at::kDouble);
  opt.step(0);
  EXPECT_TRUE(at::allclose(w.detach(), at::full({3}, 2.0 * (1 - 0.001 * 0.5), at::kDouble), 0, 1e-12));
  // A huge gradient is clipped to norm 10. This is Adam's second step after a zero-gradient one:
  // m_hat = g / (1 + b1), v_hat = g^2 / (1 + b2), so each weight moves by lr sqrt(1 + b2) / (1 + b1).
  const at::Tensor before = w.detach().clone();
  w.mutable_grad() = at::full({3}, 1e6, at::kDouble);
  const double norm = opt.step(1);
  EXPECT_NEAR(norm, std::sqrt(3.0) * 1e6, 1.0);
  EXPECT_NEAR(w.grad().norm().item<double>(), 10.0, 1e-4);
  const double lr1 = opt.schedule().lr(1);
  const at::Tensor moved = before * (1 - lr1 * 0.5) - w.detach();
  const double b1 = opt.schedule().beta1(1);
  EXPECT_TRUE(at::allclose(moved, at::full({3}, lr1 * std::sqrt(1.99) / (1 + b1), at::kDouble), 1e-5, 1e-9)) << moved;
  EXPECT_NEAR(static_cast<torch::optim::AdamOptions&>(opt.adam().param_groups()[0].options()).lr(), lr1, 1e-15);
}

// A parameter without a gradient (a module unused in this stage) is neither moved nor decayed: the
// kill-anywhere test found Stage I decaying the unused domain classifier, so a run resumed after
// Stage I started Stage II from other weights than an uninterrupted one.
TEST(OneCycle, AParameterWithoutAGradientIsNotDecayed) {
  const OneCycleOptions o = decay_options();
  at::Tensor used = at::full({2}, 2.0, at::kDouble).requires_grad_(true);
  at::Tensor unused = at::full({2}, 3.0, at::kDouble).requires_grad_(true);
  trainers::AdamOneCycle opt({used, unused}, o);
  used.mutable_grad() = at::zeros({2}, at::kDouble);
  opt.step(0);
  EXPECT_TRUE(at::allclose(used.detach(), at::full({2}, 2.0 * (1 - 0.001 * 0.5), at::kDouble), 0, 1e-12));
  EXPECT_TRUE(at::equal(unused.detach(), at::full({2}, 3.0, at::kDouble)));
}

}  // namespace
}  // namespace stal3d::test
