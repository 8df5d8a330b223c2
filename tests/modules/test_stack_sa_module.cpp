// StackSAModule (PointNet++ multi-scale set abstraction over stacked frames) against a loop-by-loop
// dense reference in eval mode, OpenPCDet's state-dict names, empty balls, gradients and options.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>

#include <set>
#include <string>
#include <vector>

#include "stal3d/modules/pfe/stack_sa_module.h"
#include "stal3d/ops/ball_query.h"
#include "stal3d/ops/group_points.h"
#include "support.h"

namespace stal3d::test {
namespace {

using nn::StackSAModule;
using nn::StackSAModuleOptions;

class StackSAModuleTest : public SeededTest {};

StackSAModuleOptions two_scales() {
  return StackSAModuleOptions().in_channels(4).radii({0.6, 1.2}).nsamples({4, 8}).mlps({{8, 6}, {5}});
}

TEST_F(StackSAModuleTest, StateDictNamesFollowOpenPCDet) {
  StackSAModule sa(two_scales());
  std::set<std::string> names;
  for (const auto& p : sa->named_parameters()) names.insert(p.key());
  for (const auto& b : sa->named_buffers()) names.insert(b.key());
  for (const char* n : {"mlps.0.0.weight", "mlps.0.1.weight", "mlps.0.1.bias", "mlps.0.1.running_mean",
                        "mlps.0.3.weight", "mlps.0.4.running_var", "mlps.1.0.weight", "mlps.1.1.bias"}) {
    EXPECT_TRUE(names.count(n)) << n;
  }
  EXPECT_FALSE(names.count("mlps.0.0.bias"));  // convs without bias, as in OpenPCDet
  EXPECT_EQ(sa->named_parameters()["mlps.0.0.weight"].sizes(), (at::IntArrayRef{8, 7, 1, 1}));  // 4 + xyz
  EXPECT_EQ(nn::output_channels(two_scales()), 11);
}

// One scale by hand: neighbours by brute force in point order, [offset, feature] inputs, each
// layer as W x, BatchNorm with its running statistics, ReLU, then the max over the slots.
at::Tensor reference_scale(const at::Tensor& xyz, const std::vector<int64_t>& n_cnt, const at::Tensor& q,
                           const std::vector<int64_t>& m_cnt, const at::Tensor& features, double radius,
                           int64_t nsample, torch::nn::SequentialImpl& mlp) {
  std::vector<at::Tensor> rows;
  int64_t p0 = 0, q0 = 0;
  for (size_t f = 0; f < n_cnt.size(); ++f) {
    for (int64_t j = q0; j < q0 + m_cnt[f]; ++j) {
      std::vector<int64_t> found;
      for (int64_t i = p0; i < p0 + n_cnt[f] && static_cast<int64_t>(found.size()) < nsample; ++i) {
        if ((xyz[i] - q[j]).pow(2).sum().item<double>() < radius * radius) found.push_back(i);
      }
      std::vector<at::Tensor> slots;
      for (int64_t s = 0; s < nsample; ++s) {
        if (found.empty()) {
          slots.push_back(at::zeros({3 + features.size(1)}, xyz.options()));
        } else {
          const int64_t i = found[s < static_cast<int64_t>(found.size()) ? s : 0];
          slots.push_back(at::cat({xyz[i] - q[j], features[i]}));
        }
      }
      at::Tensor h = at::stack(slots, 1);  // [C, S]
      for (size_t k = 0; k + 2 < mlp.size(); k += 3) {
        const at::Tensor w = mlp[k]->as<torch::nn::Conv2dImpl>()->weight.squeeze(-1).squeeze(-1);
        auto* bn = mlp[k + 1]->as<torch::nn::BatchNorm2dImpl>();
        h = w.matmul(h);
        h = (h - bn->running_mean.unsqueeze(1)) / (bn->running_var.unsqueeze(1) + 1e-5).sqrt() *
                bn->weight.unsqueeze(1) + bn->bias.unsqueeze(1);
        h = h.clamp_min(0);
      }
      rows.push_back(std::get<0>(h.max(1)));
    }
    p0 += n_cnt[f];
    q0 += m_cnt[f];
  }
  return at::stack(rows);
}

TEST_F(StackSAModuleTest, MatchesDenseReferenceInEvalMode) {
  StackSAModule sa(two_scales());
  sa->to(at::kDouble);
  {
    at::NoGradGuard no_grad;
    for (auto& b : sa->named_buffers()) {
      if (b.key().find("running_mean") != std::string::npos) b.value().normal_(0, 0.3);
      if (b.key().find("running_var") != std::string::npos) b.value().uniform_(0.5, 2.0);
    }
    for (auto& p : sa->named_parameters()) {
      if (p.key().find(".1.") != std::string::npos || p.key().find(".4.") != std::string::npos) p.value().normal_(0, 1);
    }
  }
  sa->eval();
  const std::vector<int64_t> n_cnt{60, 90}, m_cnt{10, 14};
  const at::Tensor xyz = at::rand({150, 3}, at::kDouble) * 3;
  const at::Tensor features = at::randn({150, 4}, at::kDouble);
  at::Tensor q = at::rand({24, 3}, at::kDouble) * 3;
  q[3] = at::full({3}, 40.0, at::kDouble);  // an empty ball
  const at::Tensor out = sa->forward(xyz, at::tensor(n_cnt, at::kLong), q, at::tensor(m_cnt, at::kLong), features);
  ASSERT_EQ(out.sizes(), (at::IntArrayRef{24, 11}));
  const at::Tensor ref0 = reference_scale(xyz, n_cnt, q, m_cnt, features, 0.6, 4, *sa->mlps->ptr<torch::nn::SequentialImpl>(0));
  const at::Tensor ref1 = reference_scale(xyz, n_cnt, q, m_cnt, features, 1.2, 8, *sa->mlps->ptr<torch::nn::SequentialImpl>(1));
  EXPECT_TRUE(at::allclose(out, at::cat({ref0, ref1}, 1), 1e-10, 1e-10));
}

// Training mode against OpenPCDet's layout: the grouped [offsets; features] as one [1, C, M, S]
// image through the module's own Conv2d / BatchNorm2d / ReLU layers (a clone), then the max. The
// module runs the same maps on rows and applies the first layer's feature part before grouping:
// outputs, gradients and the BatchNorm running statistics must agree.
TEST_F(StackSAModuleTest, TrainingMatchesOpenPCDetImageLayout) {
  StackSAModule sa(two_scales());
  sa->to(at::kDouble);
  auto image = std::dynamic_pointer_cast<nn::StackSAModuleImpl>(sa->clone());
  sa->train();
  image->train();
  const at::Tensor cnt = at::tensor(std::vector<int64_t>{70, 50}), qcnt = at::tensor(std::vector<int64_t>{9, 7});
  const at::Tensor xyz = at::rand({120, 3}, at::kDouble) * 3;
  const at::Tensor features = at::randn({120, 4}, at::kDouble);
  at::Tensor q = at::rand({16, 3}, at::kDouble) * 3;
  q[5] = at::full({3}, 40.0, at::kDouble);  // an empty ball
  const at::Tensor x1 = xyz.clone().requires_grad_(true), f1 = features.clone().requires_grad_(true);
  const at::Tensor x2 = xyz.clone().requires_grad_(true), f2 = features.clone().requires_grad_(true);
  const at::Tensor out = sa->forward(x1, cnt, q, qcnt, f1);
  std::vector<at::Tensor> scales;
  for (size_t s = 0; s < 2; ++s) {
    const at::Tensor idx = ops::ball_query(x2, cnt, q, qcnt, two_scales().radii()[s], two_scales().nsamples()[s]);
    const at::Tensor empty = idx.select(1, 0).lt(0).view({-1, 1, 1});
    const at::Tensor offsets = (ops::group_points(x2, idx) - q.unsqueeze(-1)).masked_fill(empty, 0);
    const at::Tensor grouped = at::cat({offsets, ops::group_points(f2, idx)}, 1);  // [M, C, S]
    const at::Tensor h =
        image->mlps->ptr<torch::nn::SequentialImpl>(s)->forward(grouped.permute({1, 0, 2}).unsqueeze(0));
    scales.push_back(std::get<0>(h.max(3)).squeeze(0).t());
  }
  const at::Tensor ref = at::cat(scales, 1);
  ASSERT_EQ(out.sizes(), ref.sizes());
  EXPECT_TRUE(at::allclose(out, ref, 1e-9, 1e-9));
  const at::Tensor w = at::randn_like(out);
  (out * w).sum().backward();
  (ref * w).sum().backward();
  EXPECT_TRUE(at::allclose(f1.grad(), f2.grad(), 1e-9, 1e-9));
  EXPECT_TRUE(at::allclose(x1.grad(), x2.grad(), 1e-9, 1e-9));
  const auto a = sa->named_parameters(), b = image->named_parameters();
  for (const auto& p : a) EXPECT_TRUE(at::allclose(p.value().grad(), b[p.key()].grad(), 1e-9, 1e-9)) << p.key();
  const auto ab = sa->named_buffers(), bb = image->named_buffers();
  for (const auto& p : ab) EXPECT_TRUE(at::allclose(p.value(), bb[p.key()], 1e-12, 1e-12)) << p.key();
}

TEST_F(StackSAModuleTest, TrainsThroughFeaturesAndOffsetsOnly) {
  StackSAModule sa(StackSAModuleOptions().in_channels(0).radii({1.0}).nsamples({6}).mlps({{8}}));
  const at::Tensor xyz = (at::rand({40, 3}) * 2).requires_grad_(true);
  const at::Tensor q = at::rand({5, 3}) * 2;
  const at::Tensor cnt = at::tensor({40}, at::kInt), qcnt = at::tensor({5}, at::kInt);
  const at::Tensor out = sa->forward(xyz, cnt, q, qcnt);
  ASSERT_EQ(out.sizes(), (at::IntArrayRef{5, 8}));
  out.pow(2).sum().backward();
  const at::Tensor g = sa->named_parameters()["mlps.0.0.weight"].grad();
  ASSERT_TRUE(g.defined());
  EXPECT_GT(g.abs().sum().item<double>(), 0.0);
  EXPECT_TRUE(xyz.grad().defined());  // offsets carry the gradient back to the grouped points
  EXPECT_TRUE(at::isfinite(xyz.grad()).all().item<bool>());
}

TEST_F(StackSAModuleTest, OptionErrorsNameTheField) {
  STAL3D_EXPECT_THROWS_WITH(StackSAModule(StackSAModuleOptions().radii({1.0}).nsamples({4, 4}).mlps({{8}})),
                            "one entry per scale");
  STAL3D_EXPECT_THROWS_WITH(StackSAModule(StackSAModuleOptions().radii({-1.0}).nsamples({4}).mlps({{8}})),
                            "radii[0] must be positive");
  STAL3D_EXPECT_THROWS_WITH(StackSAModule(StackSAModuleOptions().radii({1.0}).nsamples({4}).mlps({{}})),
                            "mlps[0] needs at least one layer");
  STAL3D_EXPECT_THROWS_WITH(StackSAModule(StackSAModuleOptions().radii({1.0}).nsamples({4}).mlps({{8}}).use_xyz(false)),
                            "need features");
  StackSAModule sa(two_scales());
  STAL3D_EXPECT_THROWS_WITH(sa->forward(at::rand({5, 3}), at::tensor({5}), at::rand({1, 3}), at::tensor({1}),
                                        at::rand({5, 3})),
                            "features must be [N = 5, 4]");
}

}  // namespace
}  // namespace stal3d::test
