// PV-RCNN's RoI head: grid points against hand-placed ones (with rotation), OpenPCDet names and
// shapes, the pooled features against the set abstraction run directly on weighted features, and
// RoIs that do not see each other in eval mode.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "stal3d/modules/roi_heads/pvrcnn_head.h"
#include "support.h"

namespace stal3d::test {
namespace {

using nn::PVRCNNHead;
using nn::PVRCNNHeadOptions;

class PVRCNNHeadTest : public SeededTest {};

TEST_F(PVRCNNHeadTest, GridPointsAreCellCentresInTheRoiFrame) {
  const std::vector<double> v{1, 2, 3, 6, 3, 9, 0,   0, 0, 0, 6, 3, 9, M_PI / 2};
  const at::Tensor rois = at::tensor(v, at::kDouble).view({2, 7});
  const at::Tensor p = nn::roi_grid_points(rois, 3);
  ASSERT_EQ(p.sizes(), (at::IntArrayRef{2, 27, 3}));
  // Cell centres at -2, 0, 2 (x), -1, 0, 1 (y), -3, 0, 3 (z); z fastest, x slowest.
  EXPECT_TRUE(at::allclose(p[0][0], at::tensor({-1.0, 1.0, 0.0}, at::kDouble)));
  EXPECT_TRUE(at::allclose(p[0][1], at::tensor({-1.0, 1.0, 3.0}, at::kDouble)));
  EXPECT_TRUE(at::allclose(p[0][3], at::tensor({-1.0, 2.0, 0.0}, at::kDouble)));
  EXPECT_TRUE(at::allclose(p[0][26], at::tensor({3.0, 3.0, 6.0}, at::kDouble)));
  // A quarter turn maps the local (x, y) to (-y, x).
  EXPECT_TRUE(at::allclose(p[1][26], at::tensor({-1.0, 2.0, 3.0}, at::kDouble), 1e-12, 1e-12));
}

TEST_F(PVRCNNHeadTest, NamesAndShapesFollowOpenPCDet) {
  PVRCNNHead head{PVRCNNHeadOptions()};
  std::set<std::string> names;
  for (const auto& p : head->named_parameters()) names.insert(p.key());
  for (const char* n : {"roi_grid_pool_layer.mlps.0.0.weight", "roi_grid_pool_layer.mlps.1.4.bias",
                        "shared_fc_layer.0.weight", "shared_fc_layer.4.weight", "shared_fc_layer.5.weight",
                        "cls_layers.0.weight", "cls_layers.4.weight", "cls_layers.7.weight", "cls_layers.7.bias",
                        "reg_layers.7.weight", "reg_layers.7.bias"}) {
    EXPECT_TRUE(names.count(n)) << n;
  }
  const auto params = head->named_parameters();
  EXPECT_EQ(params["shared_fc_layer.0.weight"].sizes(), (at::IntArrayRef{256, 128 * 216, 1}));
  EXPECT_EQ(params["reg_layers.7.weight"].sizes(), (at::IntArrayRef{7, 256, 1}));
  EXPECT_LT(params["reg_layers.7.weight"].std().item<double>(), 0.002);
}

struct Scene {
  at::Tensor rois, keypoints, features, scores;
  Scene(int64_t b, int64_t r, int64_t k, int64_t c) {
    std::vector<at::Tensor> kp;
    for (int64_t f = 0; f < b; ++f) kp.push_back(at::cat({at::full({k, 1}, static_cast<float>(f)), at::rand({k, 3}) * 8}, 1));
    keypoints = at::cat(kp);
    features = at::randn({b * k, c});
    scores = at::rand({b * k});
    rois = at::cat({at::rand({b, r, 3}) * 8, at::rand({b, r, 3}) * 2 + 1, at::rand({b, r, 1}) * 6}, 2);
  }
};

PVRCNNHeadOptions small() {
  return PVRCNNHeadOptions().input_channels(8).grid_size(3).pool_radii({1.0, 2.0}).pool_nsamples({4, 8})
      .pool_mlps({{6}, {5}}).shared_fc({16, 16}).cls_fc({8}).reg_fc({8});
}

TEST_F(PVRCNNHeadTest, PoolIsTheSetAbstractionOfScoreWeightedKeypoints) {
  PVRCNNHead head(small());
  head->eval();
  Scene s(2, 3, 50, 8);
  const at::Tensor pooled = head->pool(s.rois, s.keypoints, s.features, s.scores);
  ASSERT_EQ(pooled.sizes(), (at::IntArrayRef{6, 27, 11}));
  const at::Tensor grid = nn::roi_grid_points(s.rois.reshape({6, 7}), 3).reshape({162, 3}).contiguous();
  const at::Tensor direct = head->roi_grid_pool_layer->forward(
      s.keypoints.narrow(1, 1, 3).contiguous(), at::tensor({50, 50}), grid, at::tensor({81, 81}),
      (s.features * s.scores.unsqueeze(1)).contiguous());
  EXPECT_TRUE(at::allclose(pooled.reshape({162, 11}), direct));
  // Without scores every keypoint weighs 1.
  const at::Tensor unweighted = head->pool(s.rois, s.keypoints, s.features);
  EXPECT_FALSE(at::allclose(unweighted, pooled));
}

TEST_F(PVRCNNHeadTest, RoisDoNotSeeEachOtherInEvalMode) {
  PVRCNNHead head(small());
  head->eval();
  Scene s(2, 4, 60, 8);
  const auto all = head->forward(s.rois, s.keypoints, s.features, s.scores);
  ASSERT_EQ(all.cls_logits.sizes(), (at::IntArrayRef{2, 4, 1}));
  ASSERT_EQ(all.box_residuals.sizes(), (at::IntArrayRef{2, 4, 7}));
  const at::Tensor order = at::tensor({2, 0, 3, 1}, at::kLong);
  const auto shuffled = head->forward(s.rois.index_select(1, order), s.keypoints, s.features, s.scores);
  EXPECT_TRUE(at::allclose(shuffled.cls_logits, all.cls_logits.index_select(1, order), 1e-5, 1e-6));
  EXPECT_TRUE(at::allclose(shuffled.box_residuals, all.box_residuals.index_select(1, order), 1e-5, 1e-6));
  // Frame 1's RoIs pool frame 1's keypoints only: moving frame 0's keypoints leaves them alone.
  at::Tensor moved = s.keypoints.clone();
  moved.narrow(0, 0, 60).narrow(1, 1, 3).add_(0.3);
  const auto other = head->forward(s.rois, moved, s.features, s.scores);
  EXPECT_TRUE(at::allclose(other.cls_logits[1], all.cls_logits[1]));
  EXPECT_FALSE(at::allclose(other.cls_logits[0], all.cls_logits[0]));
}

TEST_F(PVRCNNHeadTest, TrainsAndNamesBadInputs) {
  PVRCNNHead head(small());
  Scene s(2, 4, 60, 8);
  s.features.requires_grad_(true);
  const auto out = head->forward(s.rois, s.keypoints, s.features, s.scores);
  (out.cls_logits.sum() + out.box_residuals.pow(2).sum()).backward();
  EXPECT_GT(s.features.grad().abs().sum().item<double>(), 0.0);
  STAL3D_EXPECT_THROWS_WITH(head->forward(s.rois.view({8, 7}), s.keypoints, s.features), "rois must be [B, R, 7]");
  STAL3D_EXPECT_THROWS_WITH(head->forward(s.rois, s.keypoints, s.features.narrow(1, 0, 4)),
                            "point_features must be [120, 8]");
  STAL3D_EXPECT_THROWS_WITH(head->forward(s.rois, s.keypoints, s.features, at::rand({7})), "point_scores must be [120]");
  STAL3D_EXPECT_THROWS_WITH(PVRCNNHead(PVRCNNHeadOptions().grid_size(0)), "grid_size must be positive");
}

}  // namespace
}  // namespace stal3d::test
