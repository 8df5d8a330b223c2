// stal3d::batch_norm_relu against ATen's batch_norm (training mode) followed by relu: outputs,
// batch statistics and the three gradients, in float32 and float64, with and without the ReLU.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>
#include <torch/autograd.h>

#include "stal3d/ops/batch_norm_relu.h"
#include "support.h"

namespace stal3d::test {
namespace {

class BatchNormReluTest : public SeededTest {};

struct Result {
  at::Tensor y, mean, var, gx, gw, gb;
};

Result run_ours(const at::Tensor& x0, const at::Tensor& w0, const at::Tensor& b0, const at::Tensor& probe, bool relu) {
  const at::Tensor x = x0.clone().requires_grad_(true), w = w0.clone().requires_grad_(true),
                   b = b0.clone().requires_grad_(true);
  auto [y, mean, var] = ops::batch_norm_relu(x, w, b, 1e-3, relu);
  (y * probe).sum().backward();
  return {y.detach(), mean, var, x.grad(), w.grad(), b.grad()};
}

Result run_aten(const at::Tensor& x0, const at::Tensor& w0, const at::Tensor& b0, const at::Tensor& probe, bool relu) {
  const at::Tensor x = x0.clone().requires_grad_(true), w = w0.clone().requires_grad_(true),
                   b = b0.clone().requires_grad_(true);
  const at::Tensor rm = at::zeros({x0.size(1)}, x0.options()), rv = at::ones({x0.size(1)}, x0.options());
  at::Tensor y = at::batch_norm(x, w, b, rm, rv, true, 0.0, 1e-3, false);
  if (relu) y = at::relu(y);
  (y * probe).sum().backward();
  return {y.detach(), x0.mean(0), x0.var(0, /*unbiased=*/false), x.grad(), w.grad(), b.grad()};
}

// |got - expected| <= tol * max(1, max|expected|).
::testing::AssertionResult close(const at::Tensor& got, const at::Tensor& expected, double tol) {
  const double scale = std::max(1.0, expected.abs().max().item<double>());
  const double diff = (got - expected).abs().max().item<double>();
  if (diff <= tol * scale) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max diff " << diff << " > " << tol << " x " << scale;
}

void expect_matches_aten(int64_t n, int64_t c, at::ScalarType dtype, double offset, double tol) {
  const auto opts = at::TensorOptions(dtype);
  const at::Tensor x = at::randn({n, c}, opts) * (at::rand({c}, opts) * 3 + 0.1) + offset;
  const at::Tensor w = at::randn({c}, opts), b = at::randn({c}, opts), probe = at::randn({n, c}, opts);
  for (const bool relu : {true, false}) {
    SCOPED_TRACE(::testing::Message() << n << " x " << c << " " << dtype << " offset " << offset << " relu " << relu);
    const Result ours = run_ours(x, w, b, probe, relu), ref = run_aten(x, w, b, probe, relu);
    EXPECT_TRUE(close(ours.y, ref.y, tol)) << "output";
    EXPECT_TRUE(close(ours.mean, ref.mean, tol)) << "mean";
    EXPECT_TRUE(close(ours.var, ref.var, tol)) << "var";
    EXPECT_TRUE(close(ours.gx, ref.gx, tol)) << "grad features";
    EXPECT_TRUE(close(ours.gw, ref.gw, tol)) << "grad weight";
    EXPECT_TRUE(close(ours.gb, ref.gb, tol)) << "grad bias";
  }
}

TEST_F(BatchNormReluTest, MatchesAtenBatchNormAndRelu) {
  // Row counts below, at and above one chunk of the column sums; the backbone's widths and odd ones.
  for (const int64_t n : {2, 37, 2048, 9001}) {
    for (const int64_t c : {1, 16, 64, 5}) {
      expect_matches_aten(n, c, at::kFloat, 0.0, 1e-4);
      expect_matches_aten(n, c, at::kDouble, 0.0, 1e-10);
    }
  }
}

TEST_F(BatchNormReluTest, FeaturesFarFromZeroKeepTheirPrecision) {
  // Sums are taken about the first row, so features whose mean is 1000 standard deviations from
  // zero lose no precision in float32 (E[x^2] - E[x]^2 in float would lose all of it). Reference:
  // the same float inputs in float64. Without the ReLU: with it, which near-zero outputs pass
  // depends on the last bit at this offset, and so do the gradients.
  for (const double offset : {1e3, 1e4}) {
    SCOPED_TRACE(::testing::Message() << "offset " << offset);
    const at::Tensor x = (at::randn({5000, 16}, at::kDouble) + offset).to(at::kFloat);
    const at::Tensor w = at::randn({16}), b = at::randn({16}), probe = at::randn({5000, 16});
    const Result ours = run_ours(x, w, b, probe, false);
    const Result ref = run_aten(x.to(at::kDouble), w.to(at::kDouble), b.to(at::kDouble), probe.to(at::kDouble), false);
    EXPECT_TRUE(close(ours.var.to(at::kDouble), ref.var, 2e-3)) << "var";
    EXPECT_TRUE(close(ours.y.to(at::kDouble), ref.y, 2e-3)) << "output";
    EXPECT_TRUE(close(ours.gx.to(at::kDouble), ref.gx, 2e-3)) << "grad features";
    EXPECT_TRUE(close(ours.gw.to(at::kDouble), ref.gw, 2e-3)) << "grad weight";
  }
}

TEST_F(BatchNormReluTest, ResultDoesNotDependOnTheThreadCount) {
  const at::Tensor x = at::randn({20000, 32}), w = at::randn({32}), b = at::randn({32}), probe = at::randn({20000, 32});
  const int previous = at::get_num_threads();
  at::set_num_threads(1);
  const Result one = run_ours(x, w, b, probe, true);
  at::set_num_threads(3);
  const Result three = run_ours(x, w, b, probe, true);
  at::set_num_threads(previous);
  EXPECT_TRUE(at::equal(one.y, three.y));
  EXPECT_TRUE(at::equal(one.gx, three.gx));
  EXPECT_TRUE(at::equal(one.gw, three.gw));
}

TEST_F(BatchNormReluTest, GradientsOnlyWhereAsked) {
  const at::Tensor x = at::randn({100, 4}).requires_grad_(true), w = at::randn({4}), b = at::randn({4});
  auto [y, mean, var] = ops::batch_norm_relu(x, w, b, 1e-3, true);
  EXPECT_FALSE(mean.requires_grad());
  y.sum().backward();
  EXPECT_TRUE(x.grad().defined());
  auto [gx, gw, gb] = ops::batch_norm_relu_backward(at::ones({100, 4}), x.detach(), y.detach(), w, mean, var, 1e-3,
                                                    true, {false, true, false});
  EXPECT_FALSE(gx.defined());
  EXPECT_TRUE(gw.defined());
  EXPECT_FALSE(gb.defined());
}

TEST_F(BatchNormReluTest, BadInputGivesClearErrors) {
  const at::Tensor w = at::ones({4}), b = at::zeros({4});
  STAL3D_EXPECT_THROWS_WITH(ops::batch_norm_relu(at::randn({1, 4}), w, b, 1e-3, true), "at least 2 rows, got 1");
  STAL3D_EXPECT_THROWS_WITH(ops::batch_norm_relu(at::randn({10, 5}), w, b, 1e-3, true), "weight");
  STAL3D_EXPECT_THROWS_WITH(ops::batch_norm_relu(at::randn({10}), w, b, 1e-3, true), "features");
  STAL3D_EXPECT_THROWS_WITH(ops::batch_norm_relu(at::randn({10, 4}), w, b, 0.0, true), "eps must be positive");
  STAL3D_EXPECT_THROWS_WITH(ops::batch_norm_relu(at::randn({10, 4}, at::kDouble), w, b, 1e-3, true), "weight");
}

}  // namespace
}  // namespace stal3d::test
