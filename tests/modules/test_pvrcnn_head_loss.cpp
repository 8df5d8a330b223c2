// PV-RCNN's head targets and losses: residuals in the RoI frame (rotation, backward headings), the
// decode round trip, the IoU-guided labels, the corner loss on analytic cases, and the loss with
// and without SFM's size filter.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "stal3d/modules/losses/corner_loss.h"
#include "stal3d/modules/roi_heads/pvrcnn_head_loss.h"
#include "support.h"

namespace stal3d::test {
namespace {

using namespace stal3d::nn;

at::Tensor boxes(const std::vector<double>& v) { return at::tensor(v, at::kDouble).view({-1, 7}); }

TEST(PVRCNNHeadLoss, TargetsLiveInTheRoiFrame) {
  const at::Tensor roi = boxes({5, 5, 1, 4, 2, 1.5, M_PI / 2});
  EXPECT_TRUE(at::allclose(refinement_targets(roi, roi), at::zeros({1, 7}, at::kDouble), 0, 1e-12));
  // One metre along the RoI's own x is +y in the world for a quarter-turned RoI.
  const at::Tensor t = refinement_targets(roi, boxes({5, 6, 1, 4, 2, 1.5, M_PI / 2 + 0.3}));
  const double diag = std::sqrt(4.0 * 4.0 + 2.0 * 2.0);
  EXPECT_TRUE(at::allclose(t, at::tensor(std::vector<double>{1.0 / diag, 0, 0, 0, 0, 0, 0.3}, at::kDouble).view({1, 7}), 1e-12, 1e-12));
  // A ground truth pointing backwards is the same box turned by pi.
  const at::Tensor back = refinement_targets(roi, boxes({5, 5, 1, 4, 2, 1.5, M_PI / 2 + M_PI + 0.2}));
  EXPECT_NEAR(back[0][6].item<double>(), 0.2, 1e-12);
  const at::Tensor side = refinement_targets(roi, boxes({5, 5, 1, 4, 2, 1.5, M_PI / 2 + M_PI / 2 + 0.1}));
  EXPECT_NEAR(side[0][6].item<double>(), -M_PI / 2 + 0.1, 1e-12);
}

TEST(PVRCNNHeadLoss, DecodeInvertsTheTargets) {
  const at::Tensor rois = at::cat({at::rand({20, 3}, at::kDouble) * 10, at::rand({20, 3}, at::kDouble) + 1,
                                   at::rand({20, 1}, at::kDouble) * 6 - 3}, 1);
  at::Tensor gt = rois + at::randn({20, 7}, at::kDouble) * 0.2;
  gt.select(1, 6).copy_(rois.select(1, 6) + at::rand({20}, at::kDouble) - 0.5);  // within a quarter turn
  EXPECT_TRUE(at::allclose(decode_refinement(refinement_targets(rois, gt), rois), gt, 1e-9, 1e-9));
}

TEST(PVRCNNHeadLoss, IoUGuidedLabels) {
  const at::Tensor labels = roi_iou_labels(at::tensor({0.1, 0.25, 0.5, 0.75, 0.9}, at::kDouble), 0.75, 0.25);
  EXPECT_TRUE(at::allclose(labels, at::tensor({0.0, 0.0, 0.5, 1.0, 1.0}, at::kDouble)));
}

TEST(PVRCNNHeadLoss, CornerLossAnalyticCases) {
  const at::Tensor box = boxes({1, 2, 0, 4, 2, 1.5, 0.4});
  at::Tensor flipped = box.clone();
  flipped[0][6] = 0.4 + M_PI;
  at::Tensor shifted = box.clone();
  shifted[0][0] = 1.5;
  at::Tensor far = box.clone();
  far[0][2] = 2.0;
  EXPECT_NEAR(corner_loss(box, box).item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(corner_loss(flipped, box).item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(corner_loss(shifted, box).item<double>(), 0.5 * 0.25, 1e-12);  // every corner 0.5 m off
  EXPECT_NEAR(corner_loss(far, box).item<double>(), 2.0 - 0.5, 1e-12);       // 2 m: the linear part
  // Corners of an axis-aligned box are its centre +- half sizes.
  const at::Tensor c = box_corners_3d(boxes({0, 0, 0, 4, 2, 1, 0}));
  EXPECT_TRUE(at::allclose(c[0][0], at::tensor({2.0, 1.0, -0.5}, at::kDouble)));
  EXPECT_TRUE(at::allclose(c[0][6], at::tensor({-2.0, -1.0, 0.5}, at::kDouble)));
}

SampledRois two_samples() {
  SampledRois s;
  s.rois = boxes({0, 0, 0, 4, 2, 1.5, 0,  10, 0, 0, 4, 2, 1.5, 0.5,
                  3, 3, 0, 4, 2, 1.5, 1.0,  20, 20, 0, 4, 2, 1.5, 0}).view({2, 2, 7});
  s.gt_of_rois = s.rois + at::tensor({0.3, -0.2, 0.1, 0.2, 0.1, -0.1, 0.05}, at::kDouble);
  s.iou_targets = at::tensor({0.8, 0.5, 0.6, 0.1}, at::kDouble).view({2, 2});
  s.valid = at::tensor({1, 1, 1, 0}, at::kInt).view({2, 2}).to(at::kBool);
  s.roi_labels = at::ones({2, 2}, at::kLong);
  s.rows = at::zeros({2, 2}, at::kLong);
  return s;
}

TEST(PVRCNNHeadLoss, ExactResidualsCostNothingAndSharesSumToTheBatchLoss) {
  const SampledRois s = two_samples();
  PVRCNNHeadOutput out;
  out.box_residuals = refinement_targets(s.rois, s.gt_of_rois);
  out.cls_logits = at::zeros({2, 2, 1}, at::kDouble);
  const PVRCNNLoss exact = pvrcnn_head_loss(out, s);
  EXPECT_NEAR(exact.reg.abs().sum().item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(exact.corner.sum().item<double>(), 0.0, 1e-12);
  // Zero logits: BCE = log 2 per valid RoI whatever the label, averaged over the 3 valid RoIs.
  EXPECT_NEAR(exact.cls.sum().item<double>(), std::log(2.0), 1e-12);
  EXPECT_NEAR(exact.cls[0].item<double>(), 2 * std::log(2.0) / 3, 1e-12);
  // Residuals off by 1 on every term: the two RoIs above 0.55 (one per sample) each cost
  // 1 - beta / 2 per component; the normaliser is their count.
  out.box_residuals = out.box_residuals + 1;
  const PVRCNNLoss off = pvrcnn_head_loss(out, s);
  const double per_term = (1 - 0.5 / 9.0) / 2;
  EXPECT_TRUE(at::allclose(off.reg, at::full({2, 7}, per_term, at::kDouble), 1e-9, 1e-9));
  EXPECT_GT(off.corner[0].item<double>(), 0.0);
  EXPECT_GT(off.corner[1].item<double>(), 0.0);
  // SFM on sample 1: its size terms weigh 0 and it gets no corner term; sample 0 keeps both.
  at::Tensor sfm = at::ones({2, 7}, at::kDouble);
  sfm[1].narrow(0, 3, 3).zero_();
  const at::Tensor total = weigh_refinement_loss(off, sfm, 1.0, 2.0, 0.5);
  EXPECT_NEAR(total[0].item<double>(),
              off.cls[0].item<double>() + 2.0 * 7 * per_term + 0.5 * off.corner[0].item<double>(), 1e-9);
  EXPECT_NEAR(total[1].item<double>(), off.cls[1].item<double>() + 2.0 * 4 * per_term, 1e-9);
  STAL3D_EXPECT_THROWS_WITH(weigh_refinement_loss(off, at::ones({2, 6}, at::kDouble)), "code_weights must be [2, 7]");
}

}  // namespace
}  // namespace stal3d::test
