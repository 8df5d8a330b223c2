// The loss composer against hand-computed sums, and the detector factory: every weight is applied
// once, in the composer, and the factory's detector is the one its name says.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/serialize.h>
#include <torch/utils.h>

#include "stal3d/modules/detectors/detector_factory.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "support.h"

namespace stal3d::test {
namespace {

nn::DomainLossTerms terms(const at::Tensor& cls, const at::Tensor& loc, const at::Tensor& dir, const at::Tensor& iou) {
  nn::DomainLossTerms t;
  t.cls = cls, t.loc = loc, t.dir = dir, t.iou = iou;
  return t;
}

nn::DomainLossTerms terms(double cls, std::vector<double> loc, double dir, double iou) {
  return terms(at::tensor(cls, at::kDouble), at::tensor(loc, at::kDouble), at::tensor(dir, at::kDouble),
               at::tensor(iou, at::kDouble));
}

TEST(LossComposer, AppliesEveryWeightOnceAsWritten) {
  nn::DetectionLossWeights w;
  w.cls = 1.5, w.loc = 2.0, w.dir = 0.2, w.iou = 0.7;
  w.code = {1, 1, 1, 1, 1, 1, 3};
  nn::DomainLossWeights target;
  target.weight = 0.5, target.cls = 2.0, target.box = 4.0, target.iou = 10.0;
  target.code_mask = nn::scale_filtered_code_weights();
  const nn::LossComposer c(w, {}, target);
  const nn::DomainLossTerms t = terms(0.3, {1, 2, 3, 4, 5, 6, 7}, 0.4, 0.8);
  const nn::WeightedLosses s = c.weigh(t, false);
  EXPECT_DOUBLE_EQ(s.cls.item<double>(), 0.3 * 1.5);
  EXPECT_DOUBLE_EQ(s.loc.item<double>(), (1 + 2 + 3 + 4 + 5 + 6 + 3 * 7) * 2.0);
  EXPECT_DOUBLE_EQ(s.dir.item<double>(), 0.4 * 0.2);
  EXPECT_DOUBLE_EQ(s.iou.item<double>(), 0.8 * 0.7);
  const nn::WeightedLosses g = c.weigh(t, true);
  EXPECT_DOUBLE_EQ(g.cls.item<double>(), 0.3 * 1.5 * 2.0 * 0.5);
  EXPECT_DOUBLE_EQ(g.loc.item<double>(), (1 + 2 + 3 + 3 * 7) * 2.0 * 4.0 * 0.5) << "size terms masked";
  EXPECT_DOUBLE_EQ(g.dir.item<double>(), 0.4 * 0.2 * 4.0 * 0.5);
  EXPECT_DOUBLE_EQ(g.iou.item<double>(), 0.8 * 0.7 * 10.0 * 0.5);
  const nn::DetectorLosses both{t, t};
  EXPECT_DOUBLE_EQ(c.total(both).item<double>(), (s.total() + g.total()).item<double>());
  // A method's loss: its own weight (lambda_5), 1 until one is set.
  nn::LossComposer m;
  const at::Tensor adv = at::full({}, 0.6, at::kDouble);
  EXPECT_DOUBLE_EQ(m.weigh_method("adversarial", adv).item<double>(), 0.6);
  m.set_method_weight("adversarial", 0.5);
  EXPECT_DOUBLE_EQ(m.weigh_method("adversarial", adv).item<double>(), 0.3);
  EXPECT_DOUBLE_EQ(m.weigh_method("other", adv).item<double>(), 0.6);
  STAL3D_EXPECT_THROWS_WITH(m.set_method_weight("adversarial", -1), "adversarial.loss_weight must be a finite value >= 0");
}

// PV-RCNN's further terms: keypoint segmentation follows the classification weights and switch,
// the refinement the box weights and regression mask, and a mask that filters a size component
// drops the corner loss (the corners would supervise the sizes again).
TEST(LossComposer, PointAndRefinementTermsFollowTheDomainSwitches) {
  nn::DetectionLossWeights w;
  w.point_cls = 3.0, w.refine_reg = 0.5, w.refine_corner = 2.0;
  w.refine_code = {1, 1, 1, 2, 2, 2, 1};
  nn::DomainLossWeights source;
  source.cls = 2.0, source.box = 4.0, source.weight = 0.5;
  nn::DomainLossWeights target = source;
  target.cls_on = false;
  target.code_mask = nn::scale_filtered_code_weights();
  const nn::LossComposer c(w, source, target);
  nn::DomainLossTerms t = terms(0.3, {1, 2, 3, 4, 5, 6, 7}, 0.4, 0.8);
  t.point_cls = at::tensor(0.6, at::kDouble);
  t.refine_loc = at::tensor(std::vector<double>{1, 2, 3, 4, 5, 6, 7}, at::kDouble);
  t.refine_corner = at::tensor(0.9, at::kDouble);
  const nn::WeightedLosses s = c.weigh(t, false);
  EXPECT_DOUBLE_EQ(s.point.item<double>(), 0.6 * 3.0 * 2.0 * 0.5);
  EXPECT_DOUBLE_EQ(s.refine.item<double>(), ((1 + 2 + 3 + 2 * (4 + 5 + 6) + 7) * 0.5 + 0.9 * 2.0) * 4.0 * 0.5);
  const nn::WeightedLosses g = c.weigh(t, true);
  EXPECT_DOUBLE_EQ(g.point.item<double>(), 0.0);
  EXPECT_DOUBLE_EQ(g.refine.item<double>(), (1 + 2 + 3 + 7) * 0.5 * 4.0 * 0.5) << "sizes and corners filtered";
  EXPECT_DOUBLE_EQ(s.total().item<double>(), (s.cls + s.loc + s.dir + s.iou + s.point + s.refine).item<double>());
  // SECOND-IoU's terms have neither: undefined, and the total is the four terms.
  const nn::WeightedLosses plain = c.weigh(terms(0.3, {1, 2, 3, 4, 5, 6, 7}, 0.4, 0.8), false);
  EXPECT_FALSE(plain.point.defined());
  EXPECT_FALSE(plain.refine.defined());
  EXPECT_DOUBLE_EQ(plain.total().item<double>(), (plain.cls + plain.loc + plain.dir + plain.iou).item<double>());
  nn::DetectionLossWeights bad;
  bad.refine_corner = -1;
  STAL3D_EXPECT_THROWS_WITH(nn::validate(bad), "rcnn_corner_weight must be a finite value >= 0");
}

TEST(LossComposer, ClassificationSwitchAndBadWeights) {
  nn::DomainLossWeights off;
  off.cls_on = false;
  const nn::LossComposer c({}, off);
  const at::Tensor cls = at::full({}, 0.9).requires_grad_(true);
  const nn::DomainLossTerms t = terms(cls, at::ones({7}), at::zeros({}), at::zeros({}));
  const nn::WeightedLosses w = c.weigh(t, false);
  EXPECT_EQ(w.cls.item<double>(), 0.0);
  w.total().backward();
  EXPECT_EQ(cls.grad().item<double>(), 0.0);
  nn::DetectionLossWeights bad;
  bad.dir = -0.2;
  STAL3D_EXPECT_THROWS_WITH(nn::LossComposer{bad}, "dir_weight must be a finite value >= 0");
  bad = {};
  bad.code[3] = std::nan("");
  STAL3D_EXPECT_THROWS_WITH(nn::validate(bad), "code_weights must be a finite value >= 0");
}

TEST(DetectorFactory, BuildsTheNamedDetectorAndRejectsUnknownNames) {
  EXPECT_EQ(nn::detector_names(), (std::vector<std::string>{"second_iou", "pv_rcnn"}));
  nn::AnchorClassConfig car{"Car", {{3.9, 1.6, 1.56}}, {0, 1.5708}, {-1.6}, 0.6, 0.45};
  nn::SecondIoUOptions o(3, {0.2, 0.2, 0.2}, {0, -12.8, -2, 25.6, 12.8, 2.8}, {car});
  o.backbone_channels({4, 8, 8, 8}).backbone_out_channels(8);
  o.bev_layer_nums({1, 1}).bev_num_filters({8, 16}).bev_num_upsample_filters({16, 16});
  o.roi_shared_fc({16, 16}).roi_iou_fc({16, 16});
  at::manual_seed(5);
  nn::Detector d = nn::make_detector("second_iou", o);
  at::manual_seed(5);
  nn::SecondIoU direct(o);
  ASSERT_NE(dynamic_cast<nn::SecondIoUImpl*>(d.get()), nullptr);
  EXPECT_EQ(d->class_names(), (std::vector<std::string>{"Car"}));
  // The same weights under the same names: a checkpoint of one loads into the other.
  const auto a = d->named_parameters(), b = direct->named_parameters();
  ASSERT_EQ(a.size(), b.size());
  for (const auto& p : a) EXPECT_TRUE(at::equal(p.value(), b[p.key()])) << p.key();
  STAL3D_EXPECT_THROWS_WITH(nn::make_detector("pointpillars", o), "unknown detector 'pointpillars' (known: second_iou, pv_rcnn)");
}

}  // namespace
}  // namespace stal3d::test
