// PV-RCNN's keypoint weighting head: OpenPCDet names, points-in-boxes labels with the enlarged
// ignore band, and the focal loss against the formula written out per keypoint.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "stal3d/modules/pfe/point_head_simple.h"
#include "support.h"

namespace stal3d::test {
namespace {

using nn::PointHeadSimple;
using nn::PointHeadSimpleOptions;

class PointHeadSimpleTest : public SeededTest {};

TEST_F(PointHeadSimpleTest, NamesAndShapes) {
  PointHeadSimple head(PointHeadSimpleOptions(640));
  std::set<std::string> names;
  for (const auto& p : head->named_parameters()) names.insert(p.key());
  EXPECT_EQ(names, (std::set<std::string>{"cls_layers.0.weight", "cls_layers.1.weight", "cls_layers.1.bias",
                                           "cls_layers.3.weight", "cls_layers.4.weight", "cls_layers.4.bias",
                                           "cls_layers.6.weight", "cls_layers.6.bias"}));
  const at::Tensor logits = head->forward(at::randn({10, 640}));
  EXPECT_EQ(logits.sizes(), (at::IntArrayRef{10, 1}));
  EXPECT_TRUE(at::allclose(PointHeadSimple::Impl::point_scores(logits), logits.sigmoid().squeeze(1)));
  STAL3D_EXPECT_THROWS_WITH(head->forward(at::randn({10, 64})), "point_features must be [M, 640]");
}

TEST_F(PointHeadSimpleTest, LabelsInsideIgnoredBandAndOutside) {
  PointHeadSimple agnostic(PointHeadSimpleOptions(8));
  // Frame 0: a 2 x 2 x 2 car at the origin (enlarged by 0.2: half-widths 1.1), an ignored box at
  // x = 10, a padding row. Frame 1: a pedestrian (class 2) at y = 5.
  const std::vector<double> box_values{0, 0, 0, 2, 2, 2, 0,  10, 0, 0, 2, 2, 2, 0,  0, 0, 0, 0, 0, 0, 0,
                                       0, 5, 0, 1, 1, 2, 0,  0, 0, 0, 0, 0, 0, 0,  0, 0, 0, 0, 0, 0, 0};
  const at::Tensor boxes = at::tensor(box_values, at::kDouble).view({2, 3, 7});
  const at::Tensor classes = at::tensor({1, -1, 0, 2, 0, 0}, at::kLong).view({2, 3});
  const at::Tensor pts = at::tensor({0.0, 0.5, 0.5, 0.5,    // frame 0 inside the car
                                     0.0, 1.05, 0.0, 0.0,   // frame 0 in the band
                                     0.0, 3.0, 0.0, 0.0,    // frame 0 outside
                                     0.0, 10.0, 0.0, 0.0,   // frame 0 in the ignored box
                                     1.0, 0.0, 0.0, 0.0,    // frame 1 where frame 0's car is: background
                                     1.0, 0.0, 5.2, 0.1})   // frame 1 inside the pedestrian
                             .view({6, 4});
  EXPECT_TRUE(at::equal(agnostic->assign_targets(pts, boxes, classes), at::tensor({1, -1, 0, -1, 0, 1}, at::kLong)));
  PointHeadSimple per_class(PointHeadSimpleOptions(8).num_class(3));
  EXPECT_TRUE(at::equal(per_class->assign_targets(pts, boxes, classes), at::tensor({1, -1, 0, -1, 0, 2}, at::kLong)));
  PointHeadSimple no_band(PointHeadSimpleOptions(8).gt_extra_width({0, 0, 0}));
  EXPECT_EQ(no_band->assign_targets(pts, boxes, classes)[1].item<int64_t>(), 0);
}

TEST_F(PointHeadSimpleTest, FocalLossMatchesTheFormula) {
  PointHeadSimple head(PointHeadSimpleOptions(8));
  const at::Tensor logits = at::tensor({2.0, -1.0, 0.5, -3.0, 1.5}, at::kDouble).view({5, 1});
  const at::Tensor labels = at::tensor({1, 0, -1, 0, 1}, at::kLong);
  double expected = 0;
  for (int i = 0; i < 5; ++i) {
    const double x = logits[i][0].item<double>();
    const int64_t l = labels[i].item<int64_t>();
    if (l < 0) continue;
    const double y = l > 0 ? 1.0 : 0.0, p = 1.0 / (1.0 + std::exp(-x));
    const double pt = y > 0 ? p : 1 - p, alpha = y > 0 ? 0.25 : 0.75;
    expected += alpha * std::pow(1 - pt, 2.0) * -std::log(pt);
  }
  expected /= 2.0;  // two foreground keypoints
  EXPECT_NEAR(head->loss(logits, labels).item<double>(), expected, 1e-12);
  // No foreground: the normaliser is 1.
  const at::Tensor bg = at::zeros({5}, at::kLong);
  const double p0 = 1.0 / (1.0 + std::exp(-2.0));
  EXPECT_GT(head->loss(logits, bg).item<double>(), 0.75 * p0 * p0 * -std::log(1 - p0));
  STAL3D_EXPECT_THROWS_WITH(head->loss(logits, at::zeros({4}, at::kLong)), "labels [M]");
}

TEST_F(PointHeadSimpleTest, OptionErrors) {
  STAL3D_EXPECT_THROWS_WITH(PointHeadSimple(PointHeadSimpleOptions(0)), "input_channels must be positive");
  STAL3D_EXPECT_THROWS_WITH(PointHeadSimple(PointHeadSimpleOptions(8).gt_extra_width({0.2})), "needs 3 values");
  STAL3D_EXPECT_THROWS_WITH(PointHeadSimple(PointHeadSimpleOptions(8).cls_fc({256, 0})), "cls_fc[1]");
}

}  // namespace
}  // namespace stal3d::test
