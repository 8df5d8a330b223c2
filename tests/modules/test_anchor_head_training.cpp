// Target assignment and the anchor-head losses, including the Scale Filtering
// Module's switches: size terms masked out of the regression, no classification on chosen samples.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/autograd.h>

#include <cmath>

#include "stal3d/modules/dense_heads/anchor_head_loss.h"
#include "stal3d/modules/dense_heads/box_coder.h"
#include "stal3d/modules/dense_heads/target_assigner.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "stal3d/modules/losses/losses.h"
#include "support.h"

namespace stal3d::test {
namespace {

nn::AnchorClassConfig car() { return {"Car", {{4.0, 2.0, 1.5}}, {0.0, 1.5707963}, {-0.75}, 0.6, 0.45}; }
nn::AnchorClassConfig ped() { return {"Pedestrian", {{0.8, 0.6, 1.7}}, {0.0, 1.5707963}, {-0.85}, 0.5, 0.35}; }

struct Grid {
  at::Tensor anchors, cls;
};

// 8 x 8 locations at integer x, y in [0, 7].
Grid grid(const std::vector<nn::AnchorClassConfig>& classes) {
  Grid g;
  g.anchors = nn::generate_anchors(classes, {8, 8}, {0, 0, -2, 7, 7, 2}, &g.cls);
  return g;
}

int64_t row(int64_t x, int64_t y, int64_t a, int64_t per_location) { return (y * 8 + x) * per_location + a; }

nn::AnchorTargets assign(const Grid& g, const std::vector<nn::AnchorClassConfig>& classes,
                         std::vector<std::array<double, 8>> gts) {
  std::vector<double> boxes;
  std::vector<int64_t> ids;
  for (const auto& r : gts) {
    boxes.insert(boxes.end(), r.begin(), r.begin() + 7);
    ids.push_back(static_cast<int64_t>(r[7]));
  }
  const int64_t m = static_cast<int64_t>(gts.size());
  return nn::assign_targets(g.anchors, g.cls, classes, at::tensor(boxes, at::kDouble).reshape({1, m, 7}).to(at::kFloat),
                            at::tensor(ids, at::kLong).reshape({1, m}));
}

TEST(TargetAssigner, MatchedUnmatchedAndIgnoredByThreshold) {
  const Grid g = grid({car()});
  const auto t = assign(g, {car()}, {{3, 3, 0, 4, 2, 1.5, 0, 1}});
  const at::Tensor l = t.labels[0];
  EXPECT_EQ(l[row(3, 3, 0, 2)].item<int64_t>(), 1) << "IoU 1";
  EXPECT_EQ(l[row(4, 3, 0, 2)].item<int64_t>(), 1) << "shift 1 along the length: IoU 0.6 >= matched 0.6";
  EXPECT_EQ(l[row(3, 3, 1, 2)].item<int64_t>(), 0) << "turned anchor: IoU 1/3 < unmatched 0.45";
  EXPECT_EQ(l[row(3, 4, 0, 2)].item<int64_t>(), 0) << "shift 1 across: IoU 1/3";
  EXPECT_EQ(l[row(0, 0, 0, 2)].item<int64_t>(), 0);
  EXPECT_EQ((l > 0).sum().item<int64_t>(), 3) << "(2,3), (3,3), (4,3) heading 0";
  EXPECT_TRUE(at::allclose(t.box_targets[0][row(3, 3, 0, 2)], at::zeros({7}), 0, 1e-6));
  const at::Tensor expected = nn::encode_boxes(at::tensor({3.0f, 3.0f, 0.0f, 4.0f, 2.0f, 1.5f, 0.0f}),
                                               g.anchors[row(4, 3, 0, 2)]);
  EXPECT_TRUE(at::allclose(t.box_targets[0][row(4, 3, 0, 2)], expected, 1e-5, 1e-6));
  EXPECT_EQ(t.reg_weights[0].sum().item<float>(), 3.0f);
  EXPECT_EQ(t.matched_gt[0][row(4, 3, 0, 2)].item<int64_t>(), 0);
}

TEST(TargetAssigner, BetweenThresholdsIsIgnored) {
  // Shift 0.7 along the length: overlap 3.3 x 2 = 6.6, IoU 6.6 / 9.4 = 0.702 at the nearest anchor;
  // at x = 5 the shift is 1.3: IoU 2.7 * 2 / (16 - 5.4) = 0.509, between 0.45 and 0.6 -> ignored.
  const Grid g = grid({car()});
  const auto t = assign(g, {car()}, {{3.7, 3, 0, 4, 2, 1.5, 0, 1}});
  EXPECT_EQ(t.labels[0][row(4, 3, 0, 2)].item<int64_t>(), 1);
  EXPECT_EQ(t.labels[0][row(5, 3, 0, 2)].item<int64_t>(), -1);
  EXPECT_EQ(t.reg_weights[0][row(5, 3, 0, 2)].item<float>(), 0.0f);
}

TEST(TargetAssigner, ForceMatchKeepsEveryGroundTruthIncludingTies) {
  // A 1 x 1 box over [2.7, 3.7]^2 lies inside six anchors, each at IoU 1/8 (below unmatched): the
  // 4 x 2 ones at x = 2, 3, 4 (y = 3) and the 2 x 4 ones at y = 2, 3, 4 (x = 3). All tie for the
  // GT's best IoU, so all six are force-matched.
  const Grid g = grid({car()});
  const auto t = assign(g, {car()}, {{3.2, 3.2, 0, 1, 1, 1.5, 0, 1}});
  for (const int64_t x : {2, 3, 4}) EXPECT_EQ(t.labels[0][row(x, 3, 0, 2)].item<int64_t>(), 1) << x;
  for (const int64_t y : {2, 3, 4}) EXPECT_EQ(t.labels[0][row(3, y, 1, 2)].item<int64_t>(), 1) << y;
  EXPECT_EQ((t.labels[0] > 0).sum().item<int64_t>(), 6);
  EXPECT_EQ(t.reg_weights[0].sum().item<float>(), 6.0f);
  // A larger box breaks the tie: only its best anchor is forced.
  const auto single = assign(g, {car()}, {{3.0, 3.0, 0, 1.5, 1, 1.5, 0, 1}});
  EXPECT_EQ(single.labels[0][row(3, 3, 0, 2)].item<int64_t>(), 1);
}

TEST(TargetAssigner, NegativeIdsMarkIgnoredBoxesAndPaddingIsSkipped) {
  const Grid g = grid({car()});
  const auto t = assign(g, {car()}, {{3, 3, 0, 4, 2, 1.5, 0, -1}, {0, 0, 0, 0, 0, 0, 0, 0}});
  EXPECT_EQ(t.labels[0][row(3, 3, 0, 2)].item<int64_t>(), -1);
  EXPECT_EQ(t.labels[0][row(4, 3, 0, 2)].item<int64_t>(), -1);
  EXPECT_EQ(t.labels[0][row(0, 0, 0, 2)].item<int64_t>(), 0);
  EXPECT_EQ((t.labels[0] > 0).sum().item<int64_t>(), 0);
  EXPECT_EQ(t.reg_weights.sum().item<float>(), 0.0f);
}

TEST(TargetAssigner, PerClassThresholdsAndEmptyFrames) {
  const std::vector<nn::AnchorClassConfig> classes{car(), ped()};
  const Grid g = grid(classes);
  // A pedestrian exactly on a pedestrian anchor: only pedestrian anchors (class 2) react.
  const auto t = assign(g, classes, {{2, 5, 0, 0.8, 0.6, 1.7, 0, 2}});
  EXPECT_EQ(t.labels[0][row(2, 5, 2, 4)].item<int64_t>(), 2);
  EXPECT_EQ(t.labels[0][row(2, 5, 0, 4)].item<int64_t>(), 0) << "car anchors see no car";
  // The turned pedestrian anchor (0.6 x 0.8) overlaps 0.6 x 0.6: IoU 0.36 / 0.6 = 0.6 >= 0.5.
  EXPECT_EQ(t.labels[0][row(2, 5, 3, 4)].item<int64_t>(), 2);
  EXPECT_EQ((t.labels[0] > 0).sum().item<int64_t>(), 2);
  // Shifted by 0.25 along x: IoU 0.33 / 0.63 = 0.524, matched at the pedestrian threshold 0.5 (it
  // would be ignored at the car's 0.6).
  const auto shifted = assign(g, classes, {{2.25, 5, 0, 0.8, 0.6, 1.7, 0, 2}});
  EXPECT_EQ(shifted.labels[0][row(2, 5, 2, 4)].item<int64_t>(), 2);
  const auto empty = nn::assign_targets(g.anchors, g.cls, classes, at::zeros({2, 0, 7}), at::zeros({2, 0}, at::kLong));
  EXPECT_TRUE((empty.labels == 0).all().item<bool>());
  EXPECT_EQ(empty.labels.sizes(), (at::IntArrayRef{2, 8 * 8 * 4}));
}

TEST(Losses, FocalAndSmoothL1MatchTheirFormulas) {
  const std::vector<double> xs{-3.0, -0.5, 0.0, 0.7, 2.5}, ys{0, 1, 1, 0, 1};
  const at::Tensor x = at::tensor(xs, at::kDouble).reshape({1, 5, 1});
  const at::Tensor y = at::tensor(ys, at::kDouble).reshape({1, 5, 1});
  const at::Tensor f = nn::sigmoid_focal_loss(x, y, at::full({1, 5}, 2.0, at::kDouble));
  for (int i = 0; i < 5; ++i) {
    const double p = 1 / (1 + std::exp(-xs[i]));
    const double at_ = ys[i] == 1 ? 0.25 : 0.75;
    const double pt = ys[i] == 1 ? 1 - p : p;
    const double bce = -(ys[i] * std::log(p) + (1 - ys[i]) * std::log(1 - p));
    EXPECT_NEAR(f[0][i][0].item<double>(), 2.0 * at_ * pt * pt * bce, 1e-12) << i;
  }
  const double beta = 1.0 / 9.0;
  const std::vector<double> ds{0.0, 0.05, beta, 0.3, -2.0};
  const at::Tensor p = at::tensor(ds, at::kDouble).reshape({1, 5, 1});
  const at::Tensor s = nn::weighted_smooth_l1(p, at::zeros({1, 5, 1}, at::kDouble), at::ones({1, 5}, at::kDouble),
                                              at::ones({1}, at::kDouble));
  for (int i = 0; i < 5; ++i) {
    const double d = std::fabs(ds[i]);
    EXPECT_NEAR(s[0][i][0].item<double>(), d < beta ? 0.5 * d * d / beta : d - 0.5 * beta, 1e-12) << i;
  }
  // A NaN target contributes nothing.
  const at::Tensor nan_t = at::full({1, 1, 1}, NAN, at::kDouble);
  EXPECT_EQ(nn::weighted_smooth_l1(at::ones({1, 1, 1}, at::kDouble), nan_t, at::ones({1, 1}, at::kDouble),
                                   at::ones({1}, at::kDouble))
                .item<double>(),
            0.0);
}

struct Batch2 {
  Grid g;
  nn::AnchorTargets t;
  nn::AnchorHeadOutput out;
};

Batch2 two_sample_batch() {
  Batch2 b;
  b.g = grid({car()});
  const at::Tensor boxes = at::tensor({3.0f, 3.0f, 0.0f, 4.2f, 2.1f, 1.6f, 0.1f, 5.0f, 4.0f, 0.0f, 3.8f, 1.9f, 1.4f, -0.2f})
                               .reshape({2, 1, 7});
  b.t = nn::assign_targets(b.g.anchors, b.g.cls, {car()}, boxes, at::ones({2, 1}, at::kLong));
  const int64_t n = b.g.anchors.size(0);
  b.out.cls_preds = at::randn({2, n, 1}).requires_grad_(true);
  b.out.box_preds = (at::randn({2, n, 7}) * 0.1).requires_grad_(true);
  b.out.dir_preds = at::randn({2, n, 2}).requires_grad_(true);
  return b;
}

// The anchor head's unweighted terms of a batch whose samples are source (false) or target (true).
nn::DetectorLosses domain_terms(const Batch2& b, std::vector<int64_t> is_target) {
  return nn::split_by_domain(nn::anchor_head_sample_losses(b.out, b.t, b.g.anchors, {}),
                             at::tensor(is_target).to(at::kBool));
}

TEST(AnchorHeadLoss, ScaleFilterMasksExactlyTheSizeTerms) {
  at::manual_seed(1);
  Batch2 b = two_sample_batch();
  nn::DomainLossWeights source;
  source.code_mask = nn::scale_filtered_code_weights();
  const nn::LossComposer losses({}, source);
  losses.weigh(domain_terms(b, {0, 0}).source, false).loc.backward();
  const at::Tensor grad = b.out.box_preds.grad();
  EXPECT_TRUE(at::equal(grad.narrow(2, 3, 3), at::zeros_like(grad.narrow(2, 3, 3))))
      << "size channels must get exactly zero gradient";
  const at::Tensor pos = (b.t.labels > 0);
  ASSERT_GT(pos.sum().item<int64_t>(), 0);
  for (const int64_t c : {0, 1, 2, 6}) {
    EXPECT_GT(grad.select(2, c).abs().masked_select(pos).sum().item<double>(), 0.0) << "component " << c;
  }
  EXPECT_EQ(grad.abs().masked_select(~pos.unsqueeze(-1).expand_as(grad)).sum().item<double>(), 0.0)
      << "only positives regress";
}

TEST(AnchorHeadLoss, PerDomainClassificationSwitch) {
  at::manual_seed(2);
  Batch2 b = two_sample_batch();
  nn::DomainLossWeights target;
  target.cls_on = false;
  const nn::LossComposer losses({}, {}, target);
  const nn::DetectorLosses terms = domain_terms(b, {0, 1});
  (losses.weigh(terms.source, false).cls + losses.weigh(terms.target, true).cls).backward();
  const at::Tensor grad = b.out.cls_preds.grad();
  EXPECT_GT(grad[0].abs().sum().item<double>(), 0.0);
  EXPECT_TRUE(at::equal(grad[1], at::zeros_like(grad[1]))) << "no classification gradient on the target sample";
}

TEST(AnchorHeadLoss, DomainsSplitTheBatchTermsExactly) {
  at::manual_seed(4);
  Batch2 b = two_sample_batch();
  const nn::DetectorLosses all = domain_terms(b, {0, 0});
  const nn::DetectorLosses split = domain_terms(b, {0, 1});
  EXPECT_EQ(all.target.cls.item<double>(), 0.0);
  EXPECT_NEAR((split.source.cls + split.target.cls).item<double>(), all.source.cls.item<double>(), 1e-6);
  EXPECT_TRUE(at::allclose(split.source.loc + split.target.loc, all.source.loc, 1e-5, 1e-7));
  EXPECT_NEAR((split.source.dir + split.target.dir).item<double>(), all.source.dir.item<double>(), 1e-6);
  EXPECT_GT(split.target.loc.sum().item<double>(), 0.0);
}

TEST(AnchorHeadLoss, NormalisedByPositivesPerSampleAndWeighted) {
  at::manual_seed(3);
  Batch2 b = two_sample_batch();
  const nn::WeightedLosses l = nn::LossComposer().weigh(domain_terms(b, {0, 0}).source, false);
  // Recompute the regression term directly: per sample sum over positives / #pos, mean over batch, x 2.
  double expected = 0;
  for (int64_t s = 0; s < 2; ++s) {
    const at::Tensor pos = (b.t.labels[s] > 0).nonzero().squeeze(1);
    auto [p, t] = nn::add_sin_difference(b.out.box_preds[s].index_select(0, pos).detach(),
                                         b.t.box_targets[s].index_select(0, pos));
    const at::Tensor d = (p - t).abs();
    const double beta = 1.0 / 9.0;
    expected += at::where(d < beta, 0.5 * d * d / beta, d - 0.5 * beta).sum().item<double>() / pos.numel();
  }
  EXPECT_NEAR(l.loc.item<double>(), expected / 2 * 2.0, 1e-5);
  EXPECT_NEAR(l.total().item<double>(), (l.cls + l.loc + l.dir + l.iou).item<double>(), 1e-9);
  EXPECT_GT(l.dir.item<double>(), 0.0);
}

}  // namespace
}  // namespace stal3d::test
