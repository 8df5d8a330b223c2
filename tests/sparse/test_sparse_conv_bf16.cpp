// stal3d::sparse_conv with bf16 = true (the AVX512-BF16 tiles of ops/cpu/sparse_fused_tile_bf16.h).
//
// Two independent references. (1) The FP32 op on inputs rounded to BF16 beforehand: the products
// of BF16 values are exact in FP32, so the BF16 kernel must equal it up to the order of its FP32
// sums, ~1e-6 relative; a wrong pair order, packing or tail gives errors of order 1. The forward
// rounds the features and the weight; dX rounds dY and the weight; dW rounds X and dY. (2) The
// FP32 op on the raw inputs: within BF16's error, a normwise 2^-8 (0.4 %) per dot product on
// random data (the bound is 1 %), and not equal to it (the BF16 path really ran).
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <vector>

#include "stal3d/ops/cpu_features.h"
#include "stal3d/ops/sparse_conv.h"
#include "sparse_test_utils.h"
#include "support.h"

namespace stal3d::test {
namespace {

at::Tensor rounded(const at::Tensor& t) { return t.to(at::kBFloat16).to(at::kFloat); }

double relative_error(const at::Tensor& got, const at::Tensor& want) {
  return ((got.to(at::kDouble) - want.to(at::kDouble)).norm() / want.to(at::kDouble).norm()).item<double>();
}

struct Layer {
  int64_t cin, cout;
  bool subm;
};

struct Case {
  at::Tensor features, weight, in_rows, out_rows, splits;
  int64_t num_out;
  bool subm;
};

// A layer of VoxelBackBone8x's kinds on a random grid (a few hundred sites: every tile tail).
Case make_case(const Layer& l, double density) {
  const std::vector<int64_t> shape{7, 15, 13};
  const at::Tensor sites = random_sites(2, shape, density);
  const std::vector<int64_t> k{3, 3, 3}, one{1, 1, 1};
  const std::vector<int64_t> stride = l.subm ? one : std::vector<int64_t>{2, 2, 2};
  auto [out_sites, in_rows, out_rows, splits] =
      ops::sparse_conv_rulebook(sites, shape, 2, k, stride, one, one, l.subm);
  return {at::randn({sites.size(0), l.cin}), at::randn({l.cout, 3, 3, 3, l.cin}) * 0.1, in_rows, out_rows, splits,
          out_sites.size(0), l.subm};
}

at::Tensor forward(const Case& c, const at::Tensor& f, const at::Tensor& w, bool bf16) {
  return ops::sparse_conv(f, w, c.in_rows, c.out_rows, c.splits, c.num_out, c.subm, bf16);
}

std::tuple<at::Tensor, at::Tensor> backward(const Case& c, const at::Tensor& dy, const at::Tensor& f,
                                            const at::Tensor& w, bool bf16) {
  return ops::sparse_conv_backward(dy, f, w, c.in_rows, c.out_rows, c.splits, c.subm, {true, true}, bf16);
}

// The layer shapes of the backbone (conv_input's 4 -> 16 included) and both kinds of layer.
const std::vector<Layer> kLayers = {{4, 16, true},  {16, 16, true},  {16, 32, false}, {32, 32, true},
                                    {32, 64, false}, {64, 64, true},  {64, 128, false}, {128, 128, true}};

class SparseConvBf16 : public SeededTest {
 protected:
  void SetUp() override {
    SeededTest::SetUp();
    if (!ops::cpu_has_avx512_bf16()) GTEST_SKIP() << "this CPU has no AVX512-BF16 (" << ops::cpu_feature_summary() << ")";
  }
};

TEST_F(SparseConvBf16, ForwardEqualsFp32OnRoundedInputsAndStaysWithinBf16Error) {
  for (const Layer& l : kLayers) {
    const Case c = make_case(l, 0.12);
    const at::Tensor got = forward(c, c.features, c.weight, true);
    ASSERT_EQ(got.scalar_type(), at::kFloat);
    const at::Tensor exact = forward(c, rounded(c.features), rounded(c.weight), false);
    const at::Tensor fp32 = forward(c, c.features, c.weight, false);
    SCOPED_TRACE(::testing::Message() << l.cin << " -> " << l.cout << (l.subm ? " subm" : " strided"));
    EXPECT_LT(relative_error(got, exact), 2e-6);
    EXPECT_LT(relative_error(got, fp32), 0.01);
    EXPECT_GT(relative_error(got, fp32), 1e-4) << "the products really were rounded to BF16";
  }
}

TEST_F(SparseConvBf16, BothGradientsEqualFp32OnRoundedOperands) {
  for (const Layer& l : kLayers) {
    const Case c = make_case(l, 0.12);
    const at::Tensor dy = at::randn({c.num_out, l.cout});
    const auto [dx, dw] = backward(c, dy, c.features, c.weight, true);
    // dX reads dY and W in BF16, dW reads X and dY.
    const at::Tensor dx_exact = std::get<0>(backward(c, rounded(dy), c.features, rounded(c.weight), false));
    const at::Tensor dw_exact = std::get<1>(backward(c, rounded(dy), rounded(c.features), c.weight, false));
    const auto [dx_fp32, dw_fp32] = backward(c, dy, c.features, c.weight, false);
    SCOPED_TRACE(::testing::Message() << l.cin << " -> " << l.cout << (l.subm ? " subm" : " strided"));
    ASSERT_EQ(dx.scalar_type(), at::kFloat);
    ASSERT_EQ(dw.sizes(), c.weight.sizes());
    if (l.cin % 16 == 0) {  // dX has a BF16 tile only towards 16/32/64/128 channels
      EXPECT_LT(relative_error(dx, dx_exact), 2e-6);
      EXPECT_GT(relative_error(dx, dx_fp32), 1e-4);
    } else {
      EXPECT_TRUE(at::allclose(dx, dx_fp32, 1e-5, 1e-5)) << "shapes without a BF16 tile run in FP32";
    }
    EXPECT_LT(relative_error(dx, dx_fp32), 0.01);
    EXPECT_LT(relative_error(dw, dw_exact), 2e-6);
    EXPECT_LT(relative_error(dw, dw_fp32), 0.01);
    EXPECT_GT(relative_error(dw, dw_fp32), 1e-4);
  }
}

TEST_F(SparseConvBf16, AnyThreadCountGivesTheSameBits) {
  // Each output row sums its offsets in one thread in a fixed order, and each offset's weight
  // gradient has one writer, so hand-overs between threads (more threads than cores make them
  // happen) change no bit.
  const Case c = make_case({32, 64, true}, 0.3);
  const at::Tensor dy = at::randn({c.num_out, 64});
  const int previous = at::get_num_threads();
  at::Tensor want[3];
  for (const int threads : {1, 3, 8}) {
    at::set_num_threads(threads);
    const auto [dx, dw] = backward(c, dy, c.features, c.weight, true);
    const at::Tensor got[3] = {forward(c, c.features, c.weight, true), dx, dw};
    for (int i = 0; i < 3; ++i) {
      if (threads == 1) {
        want[i] = got[i];
      } else {
        EXPECT_TRUE(at::equal(got[i], want[i])) << "output " << i << " at " << threads << " threads";
      }
    }
  }
  at::set_num_threads(previous);
}

TEST_F(SparseConvBf16, AutogradCarriesTheSettingIntoTheBackward) {
  const Case c = make_case({16, 32, true}, 0.15);
  at::Tensor grads[2][2];
  for (int bf16 = 0; bf16 < 2; ++bf16) {
    const at::Tensor f = c.features.clone().requires_grad_(true), w = c.weight.clone().requires_grad_(true);
    const at::Tensor y = forward(c, f, w, bf16 == 1);
    y.pow(2).sum().backward();
    grads[bf16][0] = f.grad();
    grads[bf16][1] = w.grad();
  }
  // The upstream gradient 2y differs by the forward's rounding too; the backward op's own test
  // above pins the exact values, this one that the flag reaches it (gradients not FP32's).
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(relative_error(grads[1][i], grads[0][i]), 0.02);
    EXPECT_GT(relative_error(grads[1][i], grads[0][i]), 1e-4);
  }
}

TEST_F(SparseConvBf16, AffineFormAppliesItsEpilogueToTheBf16Sums) {
  const Case c = make_case({32, 32, true}, 0.15);
  const at::Tensor scale = at::rand({32}) + 0.5, shift = at::randn({32});
  const at::Tensor got = ops::sparse_conv_affine(c.features, c.weight, c.in_rows, c.out_rows, c.splits, c.num_out,
                                                 true, scale, shift, true, true);
  const at::Tensor want = at::relu(forward(c, rounded(c.features), rounded(c.weight), false) * scale + shift);
  EXPECT_LT(relative_error(got, want), 2e-6);
}

TEST_F(SparseConvBf16, ShapesWithoutABf16TileRunInFp32) {
  for (const Layer& l : {Layer{5, 16, true}, Layer{16, 24, true}}) {
    const Case c = make_case(l, 0.12);
    EXPECT_TRUE(at::equal(forward(c, c.features, c.weight, true), forward(c, c.features, c.weight, false)))
        << l.cin << " -> " << l.cout;
  }
}

TEST_F(SparseConvBf16, EmptyLayersAndDoubleTensors) {
  const Case c = make_case({16, 16, false}, 0.1);
  const at::Tensor none = at::empty({0}, at::kInt);
  const at::Tensor splits = at::zeros({28}, at::kLong);
  const at::Tensor out = ops::sparse_conv(c.features, c.weight, none, none, splits, 3, false, true);
  EXPECT_TRUE(at::equal(out, at::zeros({3, 16}))) << "output sites without pairs are zero";
  STAL3D_EXPECT_THROWS_WITH(forward(c, c.features.to(at::kDouble), c.weight.to(at::kDouble), true),
                            "bf16 = true computes float32 tensors in BF16");
}

TEST(SparseConvBf16Refusal, ACpuWithoutAvx512Bf16RefusesTheSetting) {
  if (ops::cpu_has_avx512_bf16()) GTEST_SKIP() << "this CPU has AVX512-BF16: the refusal cannot be seen here";
  const Case c = make_case({16, 16, true}, 0.1);
  STAL3D_EXPECT_THROWS_WITH(forward(c, c.features, c.weight, true), "needs a CPU with AVX512-BF16");
}

}  // namespace
}  // namespace stal3d::test
