// Sparse convolution against dense torch::conv3d on small grids (forward and both gradients),
// rulebook invariants, edge cases and bad input.
#include <ATen/ATen.h>
#include <ATen/core/grad_mode.h>
#include <gtest/gtest.h>
#include <torch/autograd.h>

#include <set>
#include <tuple>

#include "stal3d/modules/sparse/sparse_tensor.h"
#include "stal3d/ops/sparse_conv.h"
#include "sparse_test_utils.h"
#include "support.h"

namespace stal3d::test {
namespace {

using ops::sparse_conv;
using ops::sparse_conv_rulebook;

struct Geometry {
  std::vector<int64_t> kernel, stride, padding, dilation;
  bool subm;
  const char* name;
};

// The layer geometries of VoxelBackBone8x, plus dilation and an anisotropic kernel.
const std::vector<Geometry> kGeometries = {
    {{3, 3, 3}, {1, 1, 1}, {1, 1, 1}, {1, 1, 1}, true, "subm k3"},
    {{3, 3, 3}, {2, 2, 2}, {1, 1, 1}, {1, 1, 1}, false, "spconv k3 s2 p1"},
    {{3, 3, 3}, {2, 2, 2}, {0, 1, 1}, {1, 1, 1}, false, "spconv4 k3 s2 p(0,1,1)"},
    {{3, 1, 1}, {2, 1, 1}, {0, 0, 0}, {1, 1, 1}, false, "conv_out k(3,1,1) s(2,1,1)"},
    {{3, 3, 3}, {1, 1, 1}, {2, 2, 2}, {2, 2, 2}, true, "subm k3 dilation 2"},
    {{1, 3, 5}, {1, 1, 1}, {0, 1, 2}, {1, 1, 1}, true, "subm k(1,3,5)"},
    {{3, 3, 3}, {1, 1, 1}, {1, 1, 1}, {1, 1, 1}, false, "regular k3 s1 p1"},
};

at::Tensor gather_sites(const at::Tensor& dense_bcdhw, const at::Tensor& sites) {
  const at::Tensor s = sites.to(at::kLong);
  return dense_bcdhw.permute({0, 2, 3, 4, 1})
      .index({s.select(1, 0), s.select(1, 1), s.select(1, 2), s.select(1, 3)});
}

// |got - expected| <= tol * max|expected|: float32 sums of thousands of products carry absolute
// errors that an elementwise relative test would flag on entries near zero.
::testing::AssertionResult close(const at::Tensor& got, const at::Tensor& expected, double tol) {
  const double scale = std::max(1.0, expected.abs().max().item<double>());
  const double diff = (got - expected).abs().max().item<double>();
  if (diff <= tol * scale) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max diff " << diff << " > " << tol << " x " << scale;
}

void check_against_dense(const Geometry& g, int64_t cin, int64_t cout, double density, at::ScalarType dtype,
                         double tol) {
  const std::vector<int64_t> shape{9, 17, 23};
  const int64_t batch = 2;
  const at::Tensor sites = random_sites(batch, shape, density);
  const auto opts = at::TensorOptions(dtype);
  const at::Tensor features = at::randn({sites.size(0), cin}, opts).requires_grad_(true);
  const at::Tensor weight = at::randn({cout, g.kernel[0], g.kernel[1], g.kernel[2], cin}, opts).requires_grad_(true);

  auto [out_sites, in_rows, out_rows, splits] =
      sparse_conv_rulebook(sites, shape, batch, g.kernel, g.stride, g.padding, g.dilation, g.subm);
  const at::Tensor out = sparse_conv(features, weight, in_rows, out_rows, splits, out_sites.size(0), g.subm);
  const at::Tensor probe = at::randn(out.sizes(), opts);
  (out * probe).sum().backward();
  const at::Tensor gf = features.grad().clone(), gw = weight.grad().clone();

  // Dense path on the same leaves.
  features.mutable_grad().reset();
  weight.mutable_grad().reset();
  nn::SparseTensor st;
  st.features = features;
  st.indices = sites;
  st.spatial_shape = shape;
  st.batch_size = batch;
  const at::Tensor dense_in = st.to_dense();
  const at::Tensor dense_w = weight.permute({0, 4, 1, 2, 3});
  const std::vector<int64_t> pad = g.subm ? std::vector<int64_t>{g.dilation[0] * (g.kernel[0] / 2),
                                                                 g.dilation[1] * (g.kernel[1] / 2),
                                                                 g.dilation[2] * (g.kernel[2] / 2)}
                                          : g.padding;
  const at::Tensor dense_out = at::conv3d(dense_in, dense_w, {}, g.stride, pad, g.dilation);
  if (!g.subm) {
    // The produced sites are exactly those whose receptive field touches an active input.
    const at::Tensor occupancy = at::conv3d(st.with_features(at::ones({sites.size(0), 1}, opts)).to_dense(),
                                            at::ones({1, 1, g.kernel[0], g.kernel[1], g.kernel[2]}, opts), {},
                                            g.stride, g.padding, g.dilation);
    const at::Tensor expected_sites = (occupancy.squeeze(1) > 0.5).nonzero().to(at::kInt);
    ASSERT_TRUE(at::equal(expected_sites, out_sites)) << g.name << ": output sites differ from the dense support";
  } else {
    ASSERT_TRUE(at::equal(out_sites, sites)) << g.name;
  }
  const at::Tensor dense_at_sites = gather_sites(dense_out, out_sites);
  ASSERT_TRUE(close(out, dense_at_sites, tol)) << g.name << " forward";
  (dense_at_sites * probe).sum().backward();
  EXPECT_TRUE(close(gf, features.grad(), tol)) << g.name << " grad features";
  EXPECT_TRUE(close(gw, weight.grad(), tol)) << g.name << " grad weight";
}

class SparseConvTest : public SeededTest {};

TEST_F(SparseConvTest, MatchesDenseConv3dFloat32) {
  for (const auto& g : kGeometries) {
    for (const double density : {0.02, 0.15, 0.6}) {
      for (const auto& [cin, cout] : std::vector<std::pair<int64_t, int64_t>>{{3, 16}, {16, 32}, {32, 8}}) {
        SCOPED_TRACE(::testing::Message() << g.name << " density " << density << " " << cin << "->" << cout);
        check_against_dense(g, cin, cout, density, at::kFloat, 1e-4);
      }
    }
  }
}

TEST_F(SparseConvTest, MatchesDenseConv3dAtWideChannels) {
  // Cout (and, for dX, Cin) of 16, 32, 64 and 128 take the fused register-tiled kernel; its row
  // groups are padded when an offset's pair count is not a multiple of the group.
  for (const auto& g : kGeometries) {
    for (const auto& [cin, cout] : std::vector<std::pair<int64_t, int64_t>>{{64, 64}, {128, 16}, {16, 128}}) {
      SCOPED_TRACE(::testing::Message() << g.name << " " << cin << "->" << cout);
      check_against_dense(g, cin, cout, 0.15, at::kFloat, 1e-4);
    }
  }
}

TEST_F(SparseConvTest, MatchesDenseConv3dOnAnyThreadCount) {
  // Each thread takes its own chunks of rows and then the tail of the others' (and offsets of the
  // weight gradient as it comes); more threads than cores make those hand-overs happen.
  const int previous = at::get_num_threads();
  for (const int threads : {1, 3, 8}) {
    at::set_num_threads(threads);
    for (const auto& g : {kGeometries[0], kGeometries[1]}) {
      SCOPED_TRACE(::testing::Message() << g.name << " at " << threads << " threads");
      check_against_dense(g, 16, 32, 0.6, at::kFloat, 1e-4);
      check_against_dense(g, 64, 16, 0.3, at::kFloat, 1e-4);
    }
  }
  at::set_num_threads(previous);
}

TEST_F(SparseConvTest, MatchesDenseConv3dFloat64) {
  for (const auto& g : kGeometries) {
    SCOPED_TRACE(g.name);
    check_against_dense(g, 5, 7, 0.1, at::kDouble, 1e-10);
  }
}

TEST_F(SparseConvTest, RulebookInvariants) {
  const std::vector<int64_t> shape{9, 17, 23};
  const at::Tensor sites = random_sites(2, shape, 0.2);
  for (const auto& g : kGeometries) {
    SCOPED_TRACE(g.name);
    auto [out_sites, in_rows, out_rows, splits] =
        sparse_conv_rulebook(sites, shape, 2, g.kernel, g.stride, g.padding, g.dilation, g.subm);
    const int64_t volume = g.kernel[0] * g.kernel[1] * g.kernel[2];
    ASSERT_EQ(splits.size(0), volume + 1);
    const int64_t* s = splits.data_ptr<int64_t>();
    const int32_t* in = in_rows.data_ptr<int32_t>();
    const int32_t* out = out_rows.data_ptr<int32_t>();
    const int32_t* si = sites.data_ptr<int32_t>();
    const int32_t* so = out_sites.data_ptr<int32_t>();
    const std::vector<int64_t> os = g.subm ? shape : ops::sparse_conv_output_shape(shape, g.kernel, g.stride, g.padding, g.dilation);
    for (int64_t k = 0; k < volume; ++k) {
      const int64_t kd = k / (g.kernel[1] * g.kernel[2]), kh = (k / g.kernel[2]) % g.kernel[1], kw = k % g.kernel[2];
      const int64_t tap[3] = {kd, kh, kw};
      if (g.subm) {
        EXPECT_EQ(s[k + 1] - s[k], s[volume - k] - s[volume - k - 1]) << "subm pair counts are symmetric";
        if (k == volume / 2) {
          EXPECT_EQ(s[k + 1] - s[k], 0) << "the centre is implicit";
        }
      }
      for (int64_t p = s[k]; p < s[k + 1]; ++p) {
        if (p > s[k]) {
          ASSERT_LT(out[p - 1], out[p]) << "pairs sorted by output, one per output per offset";
        }
        const int32_t* ri = si + 4 * in[p];
        const int32_t* ro = so + 4 * out[p];
        ASSERT_EQ(ri[0], ro[0]) << "batch elements never mix";
        for (int a = 0; a < 3; ++a) {
          const int64_t pad = g.subm ? g.dilation[a] * (g.kernel[a] / 2) : g.padding[a];
          const int64_t stride = g.subm ? 1 : g.stride[a];
          ASSERT_EQ(ri[a + 1], ro[a + 1] * stride - pad + tap[a] * g.dilation[a]);
          ASSERT_GE(ro[a + 1], 0);
          ASSERT_LT(ro[a + 1], os[a]);
        }
      }
    }
  }
}

TEST_F(SparseConvTest, SingleVoxelEmptyInputAndBatchIndependence) {
  const std::vector<int64_t> shape{5, 6, 7};
  const at::Tensor one = at::tensor({0, 2, 3, 4}, at::kInt).reshape({1, 4});
  const at::Tensor w = at::randn({4, 3, 3, 3, 2});
  const at::Tensor x = at::randn({1, 2});
  auto [o1, i1, r1, s1] = sparse_conv_rulebook(one, shape, 1, {3, 3, 3}, {1, 1, 1}, {1, 1, 1}, {1, 1, 1}, true);
  EXPECT_EQ(i1.numel(), 0);
  const at::Tensor y = sparse_conv(x, w, i1, r1, s1, 1, true);
  EXPECT_TRUE(at::allclose(y, at::mm(x, w.select(1, 1).select(1, 1).select(1, 1).t())));
  // Strided k3 s2 p1 from (2, 3, 4): z taps give outputs 1 (t=1); y: 1 (t=2), 2 (t=0); x: 2 (t=1) -> 2 sites.
  auto [o2, i2, r2, s2] = sparse_conv_rulebook(one, shape, 1, {3, 3, 3}, {2, 2, 2}, {1, 1, 1}, {1, 1, 1}, false);
  EXPECT_EQ(o2.size(0), 2);
  EXPECT_TRUE(at::equal(o2, at::tensor({0, 1, 1, 2, 0, 1, 2, 2}, at::kInt).reshape({2, 4})));
  // Empty input.
  const at::Tensor none = at::zeros({0, 4}, at::kInt);
  auto [o3, i3, r3, s3] = sparse_conv_rulebook(none, shape, 1, {3, 3, 3}, {2, 2, 2}, {1, 1, 1}, {1, 1, 1}, false);
  EXPECT_EQ(o3.size(0), 0);
  EXPECT_EQ(sparse_conv(at::zeros({0, 2}), w, i3, r3, s3, 0, false).sizes(), (at::IntArrayRef{0, 4}));
  // Two batch elements: each output equals the single-element result.
  const at::Tensor a = random_sites(1, shape, 0.3), b = random_sites(1, shape, 0.3);
  at::Tensor b2 = b.clone();
  b2.select(1, 0).fill_(1);
  const at::Tensor both = at::cat({a, b2});
  const at::Tensor xa = at::randn({a.size(0), 2}), xb = at::randn({b.size(0), 2});
  auto run = [&](const at::Tensor& sites, const at::Tensor& feats, int64_t batch) {
    auto [os, in, out, sp] = sparse_conv_rulebook(sites, shape, batch, {3, 3, 3}, {2, 2, 2}, {1, 1, 1}, {1, 1, 1}, false);
    return std::make_pair(os, sparse_conv(feats, w, in, out, sp, os.size(0), false));
  };
  auto [sa, ya] = run(a, xa, 1);
  auto [sb, yb] = run(b, xb, 1);
  auto [sab, yab] = run(both, at::cat({xa, xb}), 2);
  ASSERT_EQ(sab.size(0), sa.size(0) + sb.size(0));
  EXPECT_TRUE(at::allclose(yab.narrow(0, 0, sa.size(0)), ya, 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(yab.narrow(0, sa.size(0), sb.size(0)), yb, 1e-5, 1e-5));
}

TEST_F(SparseConvTest, AffineFormEqualsConvolutionThenScaleShiftAndRelu) {
  const std::vector<int64_t> shape{9, 17, 23};
  const at::Tensor sites = random_sites(2, shape, 0.15);
  for (const auto& g : {kGeometries[0], kGeometries[1]}) {
    for (const int64_t cout : {16, 24}) {  // the fused kernel and the GEMM path
      SCOPED_TRACE(::testing::Message() << g.name << " cout " << cout);
      auto [out_sites, in_rows, out_rows, splits] =
          sparse_conv_rulebook(sites, shape, 2, g.kernel, g.stride, g.padding, g.dilation, g.subm);
      const at::Tensor x = at::randn({sites.size(0), 32});
      const at::Tensor w = at::randn({cout, g.kernel[0], g.kernel[1], g.kernel[2], 32});
      const at::Tensor scale = at::randn({cout}), shift = at::randn({cout});
      const at::Tensor y = sparse_conv(x, w, in_rows, out_rows, splits, out_sites.size(0), g.subm) * scale + shift;
      at::NoGradGuard no_grad;
      EXPECT_TRUE(close(ops::sparse_conv_affine(x, w, in_rows, out_rows, splits, out_sites.size(0), g.subm, scale,
                                                shift, true),
                        at::relu(y), 1e-5));
      EXPECT_TRUE(close(ops::sparse_conv_affine(x, w, in_rows, out_rows, splits, out_sites.size(0), g.subm, scale,
                                                shift, false),
                        y, 1e-5));
    }
  }
  // No autograd: refused while it would be needed, and bad shapes are named.
  auto [o, i, r, sp] = sparse_conv_rulebook(sites, shape, 2, {3, 3, 3}, {1, 1, 1}, {1, 1, 1}, {1, 1, 1}, true);
  const at::Tensor x = at::randn({sites.size(0), 8});
  const at::Tensor w = at::randn({16, 3, 3, 3, 8}).requires_grad_(true);
  STAL3D_EXPECT_THROWS_WITH(ops::sparse_conv_affine(x, w, i, r, sp, o.size(0), true, at::ones({16}), at::zeros({16}),
                                                    true),
                            "inference only");
  at::NoGradGuard no_grad;
  STAL3D_EXPECT_THROWS_WITH(ops::sparse_conv_affine(x, w, i, r, sp, o.size(0), true, at::ones({15}), at::zeros({16}),
                                                    true),
                            "scale");
}

TEST_F(SparseConvTest, BadInputGivesClearErrors) {
  const std::vector<int64_t> shape{5, 6, 7};
  const std::vector<int64_t> k3{3, 3, 3}, s1{1, 1, 1}, p1{1, 1, 1};
  const at::Tensor unsorted = at::tensor({0, 1, 1, 1, 0, 0, 0, 0}, at::kInt).reshape({2, 4});
  STAL3D_EXPECT_THROWS_WITH(sparse_conv_rulebook(unsorted, shape, 1, k3, s1, p1, s1, true), "must be sorted");
  const at::Tensor dup = at::tensor({0, 1, 1, 1, 0, 1, 1, 1}, at::kInt).reshape({2, 4});
  STAL3D_EXPECT_THROWS_WITH(sparse_conv_rulebook(dup, shape, 1, k3, s1, p1, s1, true), "duplicates");
  const at::Tensor outside = at::tensor({0, 5, 0, 0}, at::kInt).reshape({1, 4});
  STAL3D_EXPECT_THROWS_WITH(sparse_conv_rulebook(outside, shape, 1, k3, s1, p1, s1, true), "is outside");
  const at::Tensor wrong_batch = at::tensor({1, 0, 0, 0}, at::kInt).reshape({1, 4});
  STAL3D_EXPECT_THROWS_WITH(sparse_conv_rulebook(wrong_batch, shape, 1, k3, s1, p1, s1, true), "is outside");
  STAL3D_EXPECT_THROWS_WITH(sparse_conv_rulebook(at::zeros({1, 3}, at::kInt), shape, 1, k3, s1, p1, s1, true),
                            "must have 4 columns");
  STAL3D_EXPECT_THROWS_WITH(sparse_conv_rulebook(at::zeros({1, 4}), shape, 1, k3, s1, p1, s1, true), "must be int32");
  STAL3D_EXPECT_THROWS_WITH(sparse_conv_rulebook(at::zeros({1, 4}, at::kInt), shape, 1, {2, 2, 2}, s1, p1, s1, true),
                            "must be odd");
  const at::Tensor one = at::zeros({1, 4}, at::kInt);
  auto [o, i, r, sp] = sparse_conv_rulebook(one, shape, 1, k3, s1, p1, s1, true);
  STAL3D_EXPECT_THROWS_WITH(sparse_conv(at::zeros({1, 3}), at::zeros({8, 3, 3, 3, 4}), i, r, sp, 1, true),
                            "features have 3 channels but the weight expects Cin = 4");
  STAL3D_EXPECT_THROWS_WITH(sparse_conv(at::zeros({1, 4}), at::zeros({8, 1, 1, 1, 4}), i, r, sp, 1, true),
                            "offset_splits has 28 entries");
  STAL3D_EXPECT_THROWS_WITH(sparse_conv(at::zeros({1, 4}), at::zeros({8, 3, 3, 3, 4}), i, r, sp, 2, true),
                            "keeps its 1 sites");
}

}  // namespace
}  // namespace stal3d::test
