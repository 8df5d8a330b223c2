// The sparse torch::nn modules: conv modules over the op, rulebook sharing by indice_key,
// BatchNorm on active sites, and VoxelBackBone8x's shapes, parameter names and gradients.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/autograd.h>

#include <set>

#include "stal3d/modules/backbones_3d/voxel_backbone8x.h"
#include "stal3d/modules/sparse/sparse_batch_norm.h"
#include "stal3d/modules/sparse/sparse_conv.h"
#include "stal3d/ops/sparse_conv.h"
#include "sparse_test_utils.h"
#include "support.h"

namespace stal3d::test {
namespace {

using nn::SparseTensor;

SparseTensor random_tensor(int64_t n, int64_t channels, std::vector<int64_t> shape, int64_t batch) {
  // Unsorted on purpose: from_unsorted must sort.
  return SparseTensor::from_unsorted(at::randn({n, channels}), random_unique_sites(n, batch, shape), shape, batch);
}

class SparseModulesTest : public SeededTest {};

TEST_F(SparseModulesTest, FromUnsortedSortsAndChecks) {
  const SparseTensor t = random_tensor(300, 3, {7, 8, 9}, 2);
  const at::Tensor idx = t.indices.to(at::kLong);
  const at::Tensor key = ((idx.select(1, 0) * 7 + idx.select(1, 1)) * 8 + idx.select(1, 2)) * 9 + idx.select(1, 3);
  EXPECT_TRUE((key.narrow(0, 1, 299) > key.narrow(0, 0, 299)).all().item<bool>());
  // Features moved with their sites: to_dense puts each feature row at its site.
  const at::Tensor dense = t.to_dense();
  EXPECT_EQ(dense.sizes(), (at::IntArrayRef{2, 3, 7, 8, 9}));
  EXPECT_TRUE(at::allclose(dense.sum(), t.features.sum(), 1e-4, 1e-4));
  const at::Tensor dup = at::tensor({0, 1, 1, 1, 0, 1, 1, 1}, at::kInt).reshape({2, 4});
  STAL3D_EXPECT_THROWS_WITH(SparseTensor::from_unsorted(at::zeros({2, 1}), dup, {2, 2, 2}, 1), "duplicate");
  STAL3D_EXPECT_THROWS_WITH(SparseTensor::from_unsorted(at::zeros({1, 1}), dup.narrow(0, 0, 1), {2, 2, 1}, 1),
                            "index x must lie in [0, 1)");
}

TEST_F(SparseModulesTest, ConvModulesShareRulebooksByKey) {
  SparseTensor t = random_tensor(400, 4, {9, 10, 11}, 1);
  nn::SubMConv3d a(nn::SparseConvOptions(4, 8, 3).padding(1).indice_key("subm1"));
  nn::SubMConv3d b(nn::SparseConvOptions(8, 8, 3).padding(1).indice_key("subm1"));
  const SparseTensor ya = a->forward(t);
  ASSERT_EQ(t.rulebooks->size(), 1u);
  const at::Tensor splits_before = t.rulebooks->at("subm1").offset_splits;
  const SparseTensor yb = b->forward(ya);
  EXPECT_EQ(t.rulebooks->size(), 1u);
  EXPECT_TRUE(t.rulebooks->at("subm1").offset_splits.is_same(splits_before)) << "rulebook rebuilt";
  // Same result as building the rulebook by hand.
  auto [o, i, r, s] = ops::sparse_conv_rulebook(t.indices, t.spatial_shape, 1, {3, 3, 3}, {1, 1, 1}, {1, 1, 1},
                                                {1, 1, 1}, true);
  EXPECT_TRUE(at::allclose(ya.features, ops::sparse_conv(t.features, a->weight, i, r, s, o.size(0), true)));
  // A key reused with another geometry is an error.
  nn::SubMConv3d c(nn::SparseConvOptions(8, 8, 3).padding(2).dilation(2).indice_key("subm1"));
  STAL3D_EXPECT_THROWS_WITH(c->forward(ya), "shared by layers of different");
  nn::SparseConv3d d(nn::SparseConvOptions(8, 16, 3).stride(2).padding(1).indice_key("spconv2"));
  const SparseTensor yd = d->forward(yb);
  EXPECT_EQ(yd.spatial_shape, (std::vector<int64_t>{5, 5, 6}));
  nn::SparseConv3d d2(nn::SparseConvOptions(16, 16, 3).stride(2).padding(1).indice_key("spconv2"));
  STAL3D_EXPECT_THROWS_WITH(d2->forward(yd), "reused on different input sites");
  STAL3D_EXPECT_THROWS_WITH(a->forward(yd), "input has 16 channels, expected 4");
}

TEST_F(SparseModulesTest, BatchNormNormalisesActiveSitesOnly) {
  const SparseTensor t = random_tensor(500, 6, {9, 10, 11}, 1).with_features(at::randn({500, 6}) * 3 + 2);
  nn::SparseBatchNorm bn(nn::SparseBatchNormOptions(6).relu(false));
  const at::Tensor y = bn->forward(t).features;
  EXPECT_TRUE(at::allclose(y.mean(0), at::zeros({6}), 1e-4, 1e-4));
  EXPECT_TRUE(at::allclose(y.var(0, false), at::ones({6}), 1e-2, 1e-2));
  EXPECT_TRUE(at::allclose(bn->running_mean, 0.01 * t.features.mean(0), 1e-5, 1e-5));
  // Running variance: unbiased, as BatchNorm1d keeps it.
  EXPECT_TRUE(at::allclose(bn->running_var, 0.99 + 0.01 * t.features.var(0, /*unbiased=*/true), 1e-5, 1e-5));
  EXPECT_EQ(bn->num_batches_tracked.item<int64_t>(), 1);
  nn::SparseBatchNorm bn_relu(nn::SparseBatchNormOptions(6));
  EXPECT_GE(bn_relu->forward(t).features.min().item<float>(), 0.0f);
  bn->eval();
  EXPECT_TRUE(at::allclose(bn->forward(t).features,
                           (t.features - bn->running_mean) / at::sqrt(bn->running_var + 1e-3), 1e-5, 1e-5));

  // Training gradients (stal3d::batch_norm_relu) match the plain composition of ATen's batch_norm
  // and relu.
  nn::SparseBatchNorm trained(nn::SparseBatchNormOptions(6));
  const at::Tensor x = t.features.clone().requires_grad_(true);
  const at::Tensor probe = at::randn({500, 6});
  (trained->forward(t.with_features(x)).features * probe).sum().backward();
  const at::Tensor x2 = t.features.clone().requires_grad_(true);
  const at::Tensor w2 = at::ones({6}).requires_grad_(true), b2 = at::zeros({6}).requires_grad_(true);
  const at::Tensor rm = at::zeros({6}), rv = at::ones({6});
  (at::relu(at::batch_norm(x2, w2, b2, rm, rv, true, 0.01, 1e-3, false)) * probe).sum().backward();
  EXPECT_TRUE(at::allclose(x.grad(), x2.grad(), 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(trained->weight.grad(), w2.grad(), 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(trained->bias.grad(), b2.grad(), 1e-5, 1e-5));
}

TEST_F(SparseModulesTest, VoxelBackBone8xShapesNamesAndGradients) {
  // The DA configuration's sparse shape gives [41,1504,1504] -> [2,188,188]; a KITTI-like small
  // grid runs the real network here.
  nn::VoxelBackBone8x da(nn::VoxelBackBone8xOptions(3, {41, 1504, 1504}));
  EXPECT_EQ(da->output_shape(), (std::vector<int64_t>{2, 188, 188}));
  nn::VoxelBackBone8x kitti(nn::VoxelBackBone8xOptions(4, {41, 1600, 1408}));
  EXPECT_EQ(kitti->output_shape(), (std::vector<int64_t>{2, 200, 176}));

  nn::VoxelBackBone8x net(nn::VoxelBackBone8xOptions(4, {41, 64, 48}).channels({8, 8, 16, 16}).out_channels(32));
  std::set<std::string> names;
  for (const auto& p : net->named_parameters()) names.insert(p.key());
  for (const auto& b : net->named_buffers()) names.insert(b.key());
  for (const char* expected : {"conv_input.0.weight", "conv_input.1.weight", "conv1.0.0.weight", "conv2.0.0.weight",
                               "conv2.2.1.running_mean", "conv4.0.0.weight", "conv_out.0.weight",
                               "conv_out.1.running_var"}) {
    EXPECT_TRUE(names.count(expected)) << "missing parameter " << expected;
  }
  EXPECT_EQ(net->conv_out->named_parameters()["0.weight"].sizes(), (at::IntArrayRef{32, 3, 1, 1, 16}));
  EXPECT_EQ(net->conv4->named_parameters()["0.0.weight"].sizes(), (at::IntArrayRef{16, 3, 3, 3, 16}));

  const SparseTensor in = random_tensor(3000, 4, {41, 64, 48}, 2);
  const SparseTensor out = net->forward(in);
  EXPECT_EQ(out.spatial_shape, (std::vector<int64_t>{2, 8, 6}));
  EXPECT_EQ(out.channels(), 32);
  EXPECT_EQ(in.rulebooks->size(), 8u) << "12 convolutions, 8 rulebooks";
  const at::Tensor dense = out.to_dense();
  EXPECT_EQ(dense.sizes(), (at::IntArrayRef{2, 32, 2, 8, 6}));
  dense.sum().backward();
  for (const auto& p : net->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_TRUE(at::isfinite(p.value().grad()).all().item<bool>()) << p.key();
  }
  EXPECT_GT(net->conv_input->named_parameters()["0.weight"].grad().abs().sum().item<double>(), 0.0);
}

TEST_F(SparseModulesTest, InferenceFoldsBatchNormIntoTheConvolutions) {
  // Eval mode without grad runs each block as one fused conv + BN + ReLU kernel; it must give the
  // eval-mode result of the separate layers (taken with grad mode on, which keeps them apart).
  nn::VoxelBackBone8x net(nn::VoxelBackBone8xOptions(4, {41, 64, 48}));  // channels 16, 32, 64, 64 -> 128
  for (auto& b : net->named_buffers()) {
    torch::NoGradGuard no_grad;
    if (b.key().find("running_mean") != std::string::npos) b.value().normal_(0.0, 0.5);
    if (b.key().find("running_var") != std::string::npos) b.value().uniform_(0.5, 2.0);
  }
  for (auto& p : net->named_parameters()) {
    torch::NoGradGuard no_grad;
    if (p.key().find(".1.") != std::string::npos) p.value().uniform_(0.5, 1.5);  // BN weight and bias
  }
  net->eval();
  const SparseTensor in = random_tensor(3000, 4, {41, 64, 48}, 2);
  const at::Tensor separate = net->forward(in.with_features(in.features)).features.detach();
  SparseTensor fresh = in;
  fresh.rulebooks = std::make_shared<nn::RulebookCache>();
  torch::NoGradGuard no_grad;
  const at::Tensor fused = net->forward(fresh).features;
  ASSERT_EQ(fused.sizes(), separate.sizes());
  EXPECT_GT(separate.abs().max().item<double>(), 0.1);
  // Twelve layers of random weights reach large activations; the two orders of float rounding
  // agree to a few ulps of the largest.
  const double scale = separate.abs().max().item<double>();
  EXPECT_LE((fused - separate).abs().max().item<double>(), 1e-5 * scale);
}

}  // namespace
}  // namespace stal3d::test
