// The gradient reversal layer: identity forward, exactly -lambda times the incoming gradient
// backward (checked bitwise and by finite differences through a small network), the module and the
// dispatcher op agree, and the DANN schedule.
#include <ATen/ATen.h>
#include <ATen/core/dispatch/Dispatcher.h>
#include <gtest/gtest.h>
#include <torch/csrc/autograd/autograd.h>

#include <cmath>

#include "stal3d/modules/adversarial/gradient_reversal.h"
#include "stal3d/ops/grad_reverse.h"
#include "support.h"

namespace stal3d::test {
namespace {

using GradReverse = SeededTest;

TEST_F(GradReverse, ForwardIsIdentityBackwardIsMinusLambdaTimesGradient) {
  for (const auto dtype : {at::kFloat, at::kDouble}) {
    for (const double lambda : {0.0, 0.37, 1.0, 2.5}) {
      const at::Tensor x = at::randn({2, 3, 4, 5}, at::TensorOptions(dtype)).requires_grad_(true);
      const at::Tensor y = ops::grad_reverse(x, lambda);
      EXPECT_TRUE(at::equal(y.detach(), x.detach()));
      EXPECT_NE(y.data_ptr(), x.data_ptr()) << "the output must not alias the input";
      const at::Tensor g = at::randn_like(x);
      const at::Tensor grad = torch::autograd::grad({y}, {x}, {g})[0];
      EXPECT_TRUE(at::equal(grad, g * (-lambda))) << "lambda " << lambda << " dtype " << dtype;
    }
  }
}

// f(x) = sum(v * tanh(W2 grl(tanh(W1 x + b1)))): finite differences see the identity forward,
// so the analytic gradients of the parameters below the GRL are -lambda times the numerical ones,
// those above it equal them.
TEST_F(GradReverse, FiniteDifferencesThroughSmallNetwork) {
  const double lambda = 0.7;
  const auto opts = at::TensorOptions(at::kDouble);
  at::Tensor w1 = at::randn({4, 3}, opts).requires_grad_(true);
  at::Tensor b1 = at::randn({4}, opts).requires_grad_(true);
  at::Tensor w2 = at::randn({2, 4}, opts).requires_grad_(true);
  const at::Tensor v = at::randn({2}, opts), x = at::randn({5, 3}, opts);
  auto f = [&](bool reverse) {
    at::Tensor h = at::tanh(at::matmul(x, w1.t()) + b1);
    if (reverse) h = ops::grad_reverse(h, lambda);
    return (at::tanh(at::matmul(h, w2.t())) * v).sum();
  };
  const auto grads = torch::autograd::grad({f(true)}, {w1, b1, w2});
  const double eps = 1e-6;
  const std::vector<std::pair<at::Tensor*, double>> params = {{&w1, -lambda}, {&b1, -lambda}, {&w2, 1.0}};
  for (size_t p = 0; p < params.size(); ++p) {
    at::Tensor& t = *params[p].first;
    const at::Tensor flat_grad = grads[p].reshape(-1);
    for (int64_t i = 0; i < t.numel(); ++i) {
      double numeric;
      {
        at::NoGradGuard no_grad;
        at::Tensor flat = t.view(-1);
        const double orig = flat[i].item<double>();
        flat[i] = orig + eps;
        const double up = f(true).item<double>();
        flat[i] = orig - eps;
        const double down = f(true).item<double>();
        flat[i] = orig;
        numeric = (up - down) / (2 * eps);
      }
      EXPECT_NEAR(flat_grad[i].item<double>(), params[p].second * numeric, 1e-7) << "parameter " << p << " entry " << i;
    }
  }
}

TEST_F(GradReverse, ModuleMatchesDispatcherOp) {
  nn::GradientReversal grl(nn::GradientReversalOptions(0.25));
  const at::Tensor x = at::randn({3, 6}).requires_grad_(true);
  const at::Tensor g = at::randn({3, 6});
  // The op through the dispatcher by its schema name, as any LibTorch or Python caller sees it.
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::grad_reverse", "")
                             .typed<at::Tensor(const at::Tensor&, double)>();
  const at::Tensor y_op = op.call(x, 0.25);
  const at::Tensor y_mod = grl->forward(x);
  EXPECT_TRUE(at::equal(y_op, y_mod));
  const at::Tensor g_op = torch::autograd::grad({y_op}, {x}, {g})[0];
  const at::Tensor g_mod = torch::autograd::grad({y_mod}, {x}, {g})[0];
  EXPECT_TRUE(at::equal(g_op, g_mod));
  grl->set_lambda(2.0);
  const at::Tensor g2 = torch::autograd::grad({grl->forward(x)}, {x}, {g})[0];
  EXPECT_TRUE(at::equal(g2, g * -2.0));
}

TEST_F(GradReverse, RejectsBadInput) {
  STAL3D_EXPECT_THROWS_WITH(ops::grad_reverse(at::ones({2}), -1.0), "lambda must be finite and >= 0, got -1");
  STAL3D_EXPECT_THROWS_WITH(ops::grad_reverse(at::ones({2}), NAN), "lambda must be finite");
  STAL3D_EXPECT_THROWS_WITH(ops::grad_reverse(at::ones({2}, at::kLong), 1.0), "x must be floating point, got Long");
  nn::GradientReversal grl;
  STAL3D_EXPECT_THROWS_WITH(grl->set_lambda(-0.5), "GradientReversal: lambda must be finite and >= 0, got -0.5");
}

TEST(GrlSchedule, DannScheduleAndFixed) {
  EXPECT_EQ(nn::dann_lambda(0.0), 0.0);
  EXPECT_NEAR(nn::dann_lambda(1.0), std::tanh(5.0), 1e-15);  // 2 / (1 + e^-2a) - 1 = tanh(a)
  EXPECT_NEAR(nn::dann_lambda(0.1), std::tanh(0.5), 1e-15);
  double previous = -1;
  for (int i = 0; i <= 20; ++i) {
    const double l = nn::dann_lambda(i / 20.0);
    EXPECT_GT(l, previous);
    EXPECT_LT(l, 1.0);
    previous = l;
  }
  nn::GrlScheduleOptions dann;
  dann.schedule(nn::GrlSchedule::kDann).lambda(0.5);
  EXPECT_NEAR(nn::grl_lambda(dann, 0.3), 0.5 * std::tanh(1.5), 1e-15);
  nn::GrlScheduleOptions fixed;
  fixed.lambda(0.8);
  EXPECT_EQ(nn::grl_lambda(fixed, 0.0), 0.8);
  EXPECT_EQ(nn::grl_lambda(fixed, 1.0), 0.8);
  STAL3D_EXPECT_THROWS_WITH(nn::dann_lambda(1.5), "training progress must be in [0, 1], got 1.5");
}

}  // namespace
}  // namespace stal3d::test
