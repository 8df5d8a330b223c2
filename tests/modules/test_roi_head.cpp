// ROI grid pooling against hand-computed bilinear samples, proposals, ROI sampling and
// post-processing score types.
#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "stal3d/modules/detectors/post_processing.h"
#include "stal3d/modules/roi_heads/proposal_layer.h"
#include "stal3d/modules/roi_heads/roi_grid_pool.h"
#include "stal3d/modules/roi_heads/roi_sampler.h"
#include "stal3d/modules/roi_heads/second_head.h"
#include "support.h"

namespace stal3d::test {
namespace {

TEST(RoiGridPool, SamplesTheAffineGridWithAlignCorners) {
  // A linear feature map f(x, y) = 2 x + 3 y + 1 (pixel units): bilinear interpolation is exact on
  // it, so every sample must equal f at the hand-computed pixel position.
  const int64_t h = 20, w = 24;
  const at::Tensor xs = at::arange(w, at::kDouble).view({1, w}).expand({h, w});
  const at::Tensor ys = at::arange(h, at::kDouble).view({h, 1}).expand({h, w});
  const at::Tensor f = (2 * xs + 3 * ys + 1).view({1, 1, h, w});
  nn::RoiGridPoolOptions o;
  o.grid_size = 7;
  o.point_cloud_range = {0, -8, -2, 19.2, 8, 2};
  o.voxel_size = {0.1, 0.1, 0.2};
  o.downsample = 8;  // one BEV pixel = 0.8 m
  const double r = 0.4;
  const at::Tensor roi = at::tensor({8.0, 0.5, 0.0, 4.0, 2.0, 1.5, r}, at::kDouble).view({1, 1, 7});
  const at::Tensor pooled = nn::roi_grid_pool(f, roi, o);
  ASSERT_EQ(pooled.sizes(), (at::IntArrayRef{1, 1, 7, 7}));
  const double x1 = (8.0 - 2.0 - 0.0) / 0.8, x2 = (8.0 + 2.0) / 0.8;
  const double y1 = (0.5 - 1.0 + 8.0) / 0.8, y2 = (0.5 + 1.0 + 8.0) / 0.8;
  for (int i = 0; i < 7; ++i) {
    for (int j = 0; j < 7; ++j) {
      const double u = -1 + 2.0 * j / 6, v = -1 + 2.0 * i / 6;
      // Normalised coordinates of the reference's matrix (scaling after the rotation), then
      // align_corners: pixel = (n + 1) / 2 * (size - 1).
      const double nx = (x2 - x1) / (w - 1) * (std::cos(r) * u - std::sin(r) * v) + (x1 + x2 - w + 1) / (w - 1);
      const double ny = (y2 - y1) / (h - 1) * (std::sin(r) * u + std::cos(r) * v) + (y1 + y2 - h + 1) / (h - 1);
      const double px = (nx + 1) / 2 * (w - 1), py = (ny + 1) / 2 * (h - 1);
      EXPECT_NEAR(pooled[0][0][i][j].item<double>(), 2 * px + 3 * py + 1, 1e-9) << i << "," << j;
    }
  }
  // Heading 0: the grid spans exactly [x1, x2] x [y1, y2].
  const at::Tensor flat = at::tensor({8.0, 0.5, 0.0, 4.0, 2.0, 1.5, 0.0}, at::kDouble).view({1, 1, 7});
  const at::Tensor p0 = nn::roi_grid_pool(f, flat, o);
  EXPECT_NEAR(p0[0][0][0][0].item<double>(), 2 * x1 + 3 * y1 + 1, 1e-9);
  EXPECT_NEAR(p0[0][0][6][6].item<double>(), 2 * x2 + 3 * y2 + 1, 1e-9);
}

TEST(Proposals, NmsOnTheMaxLogitAndPadding) {
  // Three boxes: two overlapping (IoU 0.6 > 0.5), one apart; class logits over 2 classes.
  const at::Tensor boxes = at::tensor({0.f, 0.f, 0.f, 4.f, 2.f, 1.f, 0.f, 1.f, 0.f, 0.f, 4.f, 2.f, 1.f, 0.f,
                                       10.f, 0.f, 0.f, 4.f, 2.f, 1.f, 0.f})
                               .view({1, 3, 7});
  const at::Tensor logits = at::tensor({0.1f, 2.0f, 3.0f, -1.0f, -0.5f, -2.0f}).view({1, 3, 2});
  const nn::Proposals p = nn::propose(boxes, logits, {100, 5, 0.5});
  EXPECT_EQ(p.rois.sizes(), (at::IntArrayRef{1, 5, 7}));
  EXPECT_TRUE(at::equal(p.valid[0], at::tensor({1, 1, 0, 0, 0}).to(at::kBool)));
  EXPECT_EQ(p.roi_labels[0][0].item<int64_t>(), 1) << "box 1, class 0 logit 3.0";
  EXPECT_EQ(p.roi_labels[0][1].item<int64_t>(), 1) << "box 2: best logit -0.5, of class 1";
  EXPECT_FLOAT_EQ(p.roi_scores[0][0].item<float>(), 3.0f);
  EXPECT_FLOAT_EQ(p.rois[0][1][0].item<float>(), 10.0f);
  EXPECT_EQ(p.roi_labels[0][2].item<int64_t>(), 0);
}

TEST(Proposals, ADivergedHeadIsNamedAsSuch) {
  // One overflowed box size (exp of a huge logit) or one NaN logit: the error says the model
  // diverged and which output holds it, where NMS alone would only say "boxes must be finite".
  const at::Tensor boxes = at::tensor({0.f, 0.f, 0.f, 4.f, 2.f, 1.f, 0.f, 10.f, 0.f, 0.f, 4.f, 2.f, 1.f, 0.f})
                               .view({1, 2, 7});
  const at::Tensor logits = at::tensor({0.1f, 2.0f, 3.0f, -1.0f}).view({1, 2, 2});
  EXPECT_NO_THROW(nn::propose(boxes, logits, {100, 5, 0.5}));
  at::Tensor overflowed = boxes.clone();
  overflowed[0][1][3] = std::numeric_limits<float>::infinity();
  STAL3D_EXPECT_THROWS_WITH(nn::propose(overflowed, logits, {100, 5, 0.5}), "decoded boxes for frame 0");
  STAL3D_EXPECT_THROWS_WITH(nn::propose(overflowed, logits, {100, 5, 0.5}), "the model has diverged");
  at::Tensor nan_logits = logits.clone();
  nan_logits[0][0][1] = std::numeric_limits<float>::quiet_NaN();
  STAL3D_EXPECT_THROWS_WITH(nn::propose(boxes, nan_logits, {100, 5, 0.5}), "class logits for frame 0");
}

TEST(RoiSampler, ForegroundHardAndEasyBackground) {
  nn::Proposals p;
  // ROI 0 on the GT (IoU 1), ROI 1 half-overlapping (hard bg), ROI 2 far (easy bg), ROI 3 on an
  // ignored GT (negative id: never a match).
  p.rois = at::tensor({0.f, 0.f, 0.f, 4.f, 2.f, 1.5f, 0.f, 2.f, 0.f, 0.f, 4.f, 2.f, 1.5f, 0.f, 30.f, 0.f, 0.f, 4.f, 2.f,
                       1.5f, 0.f, 10.f, 10.f, 0.f, 4.f, 2.f, 1.5f, 0.f})
               .view({1, 4, 7});
  p.roi_scores = at::zeros({1, 4});
  p.roi_labels = at::ones({1, 4}, at::kLong);
  p.valid = at::ones({1, 4}, at::kBool);
  const at::Tensor gt = at::tensor({0.f, 0.f, 0.f, 4.f, 2.f, 1.5f, 0.f, 10.f, 10.f, 0.f, 4.f, 2.f, 1.5f, 0.f}).view({1, 2, 7});
  const at::Tensor ids = at::tensor({1, -1}, at::kLong).view({1, 2});
  nn::RoiSamplerOptions o;
  o.roi_per_image = 16;
  const nn::SampledRois s = nn::sample_rois(p, gt, ids, o);
  EXPECT_TRUE(s.valid.all().item<bool>());
  const at::Tensor rows = s.rows[0];
  EXPECT_EQ((rows == 0).sum().item<int64_t>(), 1) << "one foreground, drawn without replacement";
  // 15 background: hard share min(int(15 * 0.8), #hard = 1) = 1, the other 14 easy, drawn with
  // replacement from ROIs 2 and 3.
  EXPECT_EQ((rows == 1).sum().item<int64_t>(), 1);
  EXPECT_EQ(((rows == 2) | (rows == 3)).sum().item<int64_t>(), 14);
  EXPECT_NEAR(s.iou_targets[0].index({rows == 0}).item<double>(), 1.0, 1e-6);
  EXPECT_NEAR(s.iou_targets[0].index({rows == 1})[0].item<double>(), 1.0 / 3.0, 1e-5);
  EXPECT_EQ(s.iou_targets[0].index({rows == 3}).sum().item<double>(), 0.0) << "ignored GT never matches";
  // The matched GT of the foreground and the hard background is the class-1 GT.
  EXPECT_TRUE(at::equal(s.gt_of_rois[0].index({rows == 0})[0], gt[0][0]));
  EXPECT_TRUE(at::equal(s.gt_of_rois[0].index({rows == 1})[0], gt[0][0]));
}

at::Generator seeded(uint64_t seed) { return at::make_generator<at::CPUGeneratorImpl>(seed); }

// Training draws (which ROIs are sampled, the IoU head's dropout masks) come from the generator
// the caller passes: the same seed gives the same draws, they are the draws LibTorch's own
// functions make from a global generator seeded alike, and the global generator is left alone.
TEST(RoiSampler, DrawsFromTheGeneratorItIsGiven) {
  nn::Proposals p;
  p.rois = at::zeros({1, 40, 7});
  p.rois.select(2, 0).copy_(at::arange(40, at::kFloat) * 5);  // ROI 0 on the GT, the rest far away
  p.rois.narrow(2, 3, 3).fill_(2.0);
  p.roi_scores = at::zeros({1, 40});
  p.roi_labels = at::ones({1, 40}, at::kLong);
  p.valid = at::ones({1, 40}, at::kBool);
  const at::Tensor gt = at::tensor({0.f, 0.f, 0.f, 2.f, 2.f, 2.f, 0.f}).view({1, 1, 7});
  const at::Tensor ids = at::ones({1, 1}, at::kLong);
  nn::RoiSamplerOptions o;
  o.roi_per_image = 24;
  const at::Tensor global_before = at::detail::getDefaultCPUGenerator().get_state();
  const at::Tensor a = nn::sample_rois(p, gt, ids, o, seeded(7)).rows;
  const at::Tensor b = nn::sample_rois(p, gt, ids, o, seeded(7)).rows;
  const at::Tensor c = nn::sample_rois(p, gt, ids, o, seeded(8)).rows;
  EXPECT_TRUE(at::equal(at::detail::getDefaultCPUGenerator().get_state(), global_before));
  EXPECT_TRUE(at::equal(a, b));
  EXPECT_FALSE(at::equal(a, c)) << "23 draws with replacement from 39 easy ROIs: another seed differs";
  at::manual_seed(7);
  EXPECT_TRUE(at::equal(nn::sample_rois(p, gt, ids, o).rows, a));
}

TEST(SecondHead, TrainingDropoutDrawsFromTheGeneratorItIsGiven) {
  nn::RoiGridPoolOptions pool;
  pool.grid_size = 3;
  pool.point_cloud_range = {0, -8, -2, 16, 8, 2};
  pool.voxel_size = {0.1, 0.1, 0.2};
  pool.downsample = 8;
  at::manual_seed(3);
  nn::SECONDHead head(nn::SECONDHeadOptions(4, pool).shared_fc({16, 16}).iou_fc({16, 16}).dropout(0.3));
  head->train();
  const at::Tensor features = at::randn({1, 4, 20, 20});
  const at::Tensor rois = at::tensor({5.f, 0.f, 0.f, 4.f, 2.f, 1.5f, 0.3f, 9.f, 2.f, 0.f, 4.f, 2.f, 1.5f, -0.2f,
                                      12.f, -3.f, 0.f, 3.f, 2.f, 1.5f, 1.0f})
                            .view({1, 3, 7});
  const at::Tensor global_before = at::detail::getDefaultCPUGenerator().get_state();
  const at::Tensor a = head->forward(features, rois, seeded(11));
  EXPECT_TRUE(at::equal(at::detail::getDefaultCPUGenerator().get_state(), global_before));
  EXPECT_TRUE(at::equal(head->forward(features, rois, seeded(11)), a));
  EXPECT_FALSE(at::equal(head->forward(features, rois, seeded(12)), a)) << "the masks change with the seed";
  // LibTorch's Dropout modules of the same layers, run by their Sequential from the global generator.
  at::manual_seed(11);
  const at::Tensor pooled = nn::roi_grid_pool(features, rois, pool);
  const at::Tensor reference =
      head->iou_layers->forward(head->shared_fc_layer->forward(pooled.reshape({3, -1, 1}))).reshape({1, 3});
  EXPECT_TRUE(at::equal(reference, a));
  head->eval();
  EXPECT_TRUE(at::equal(head->forward(features, rois, seeded(11)), head->forward(features, rois, seeded(12))))
      << "no dropout in evaluation";
}

TEST(PostProcessing, ScoreTypesThresholdAndNms) {
  nn::Proposals p;
  p.rois = at::tensor({0.f, 0.f, 0.f, 4.f, 2.f, 1.f, 0.f, 0.5f, 0.f, 0.f, 4.f, 2.f, 1.f, 0.f, 10.f, 0.f, 0.f, 4.f, 2.f,
                       1.f, 0.f})
               .view({1, 3, 7});
  p.roi_scores = at::tensor({2.0f, 3.0f, -3.0f}).view({1, 3});  // cls = sigmoid
  p.roi_labels = at::ones({1, 3}, at::kLong);
  p.valid = at::tensor({1, 1, 1}).to(at::kBool).view({1, 3});
  const at::Tensor iou_logits = at::tensor({1.0f, -1.0f, 0.5f}).view({1, 3});
  nn::PostProcessingOptions o;
  o.score_thresh = 0.2;
  o.nms_thresh = 0.1;
  o.score_type = "iou";
  auto f = nn::post_process(p, iou_logits, o)[0];
  // iou scores 0.73, 0.27, 0.62: box 0 wins over the overlapping box 1; box 2 stays.
  ASSERT_EQ(f.boxes.size(0), 2);
  EXPECT_NEAR(f.scores[0].item<double>(), 1 / (1 + std::exp(-1.0)), 1e-6);
  EXPECT_FLOAT_EQ(f.boxes[1][0].item<float>(), 10.0f);
  o.score_type = "cls";
  f = nn::post_process(p, iou_logits, o)[0];
  // cls scores 0.88, 0.95, 0.047: box 1 wins, box 2 falls below the threshold.
  ASSERT_EQ(f.boxes.size(0), 1);
  EXPECT_FLOAT_EQ(f.boxes[0][0].item<float>(), 0.5f);
  o.score_type = "hybrid_iou_cls";
  o.iou_score_weight = 0.9;
  o.cls_score_weight = 0.1;
  f = nn::post_process(p, iou_logits, o)[0];
  EXPECT_NEAR(f.scores[0].item<double>(), 0.9 / (1 + std::exp(-1.0)) + 0.1 / (1 + std::exp(-2.0)), 1e-6);
  o.cls_score_weight = 0.2;
  STAL3D_EXPECT_THROWS_WITH(nn::post_process(p, iou_logits, o), "weights must sum to 1");
  o.score_type = "max";
  STAL3D_EXPECT_THROWS_WITH(nn::post_process(p, iou_logits, o), "score_type must be");
}

}  // namespace
}  // namespace stal3d::test
