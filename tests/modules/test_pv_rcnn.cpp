// The whole PV-RCNN detector behind nn::Detector: OpenPCDet's module names and the DA config's
// channel table, it overfits one small frame with refined boxes, its predictions survive a
// checkpoint round trip, the loss terms come per domain with the refinement filtered as SFM says,
// and a frame without points in range does not stop a batch.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/optim/adam.h>
#include <torch/serialize.h>
#include <torch/utils.h>

#include <filesystem>
#include <set>

#include "modules/checkpoint_round_trip.h"
#include "modules/synthetic_cars.h"
#include "stal3d/modules/detectors/detector_factory.h"
#include "stal3d/modules/detectors/pv_rcnn.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "stal3d/ops/iou3d.h"
#include "support.h"

namespace stal3d::test {
namespace {

using cars::synthetic_frame;

nn::PVRCNNOptions lite_options() {
  nn::PVRCNNPartsOptions p;
  p.num_keypoints = 512;
  p.num_output_features = 32;
  p.raw_mlps = {{8, 8}, {8, 8}};
  for (auto& s : p.voxel_sources) s.mlps = {{16, 16}, {16, 16}};
  p.point_cls_fc = {32, 32};
  p.roi_head.grid_size(4).pool_mlps({{16, 16}, {16, 16}}).shared_fc({64, 64}).cls_fc({32, 32}).reg_fc({32, 32});
  return nn::PVRCNNOptions(cars::lite_trunk_options(), p);
}

// Two copies of the frame: the first from the source, the second from the target.
nn::Batch two_domain_batch() {
  const nn::Batch one = synthetic_frame(nullptr);
  nn::Batch b = one;
  b.batch_size = 2;
  b.voxels = at::cat({one.voxels, one.voxels});
  b.num_points = at::cat({one.num_points, one.num_points});
  at::Tensor second = one.coords.clone();
  second.select(1, 0).fill_(1);
  b.coords = at::cat({one.coords, second});
  b.points = {one.points[0], one.points[0]};
  b.gt_boxes = at::cat({one.gt_boxes, one.gt_boxes});
  b.gt_classes = at::cat({one.gt_classes, one.gt_classes});
  b.is_target = at::tensor(std::vector<int64_t>{0, 1}).to(at::kBool);
  return b;
}

TEST(PVRCNN, DaModelFollowsOpenPCDetNamesAndChannels) {
  nn::AnchorClassConfig car{"Car", {{4.2, 2.0, 1.6}}, {0, 1.57}, {0}, 0.55, 0.40};
  nn::PVRCNN da(nn::PVRCNNOptions(nn::SecondIoUOptions(3, {0.1, 0.1, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, {car})));
  // pvrcnn_old_anchor.yaml: bev (256) + x_conv3 (2 x 64) + x_conv4 (2 x 64) + raw points (2 x 16).
  EXPECT_EQ(da->pfe->fused_input_channels(), 256 + 128 + 128 + 32);
  EXPECT_EQ(da->pfe->options.num_keypoints(), 4096);
  ASSERT_EQ(da->pfe->options.voxel_sources().size(), 2u);
  EXPECT_EQ(da->pfe->options.voxel_sources()[0].downsample, 4);
  EXPECT_EQ(da->pfe->options.voxel_sources()[0].sa.in_channels(), 64);
  EXPECT_EQ(da->pfe->options.voxel_sources()[1].downsample, 8);
  EXPECT_EQ(da->pfe->options.raw_points().in_channels(), 0) << "x, y, z only: no point features beyond them";
  EXPECT_EQ(da->point_head->options.input_channels(), 544);
  EXPECT_EQ(da->roi_head->options.input_channels(), 128);
  EXPECT_EQ(da->class_names(), (std::vector<std::string>{"Car"}));
  std::set<std::string> names;
  for (const auto& p : da->named_parameters()) names.insert(p.key());
  for (const char* n : {"vfe", "backbone_3d.conv_input.0.weight", "backbone_2d.blocks.0.1.weight",
                        "dense_head.conv_cls.weight", "pfe.SA_layers.0.mlps.0.0.weight",
                        "pfe.SA_layers.1.mlps.1.3.weight", "pfe.SA_rawpoints.mlps.0.0.weight",
                        "pfe.vsa_point_feature_fusion.0.weight", "point_head.cls_layers.0.weight",
                        "roi_head.roi_grid_pool_layer.mlps.0.0.weight", "roi_head.shared_fc_layer.0.weight",
                        "roi_head.cls_layers.0.weight", "roi_head.reg_layers.0.weight"}) {
    if (std::string(n) == "vfe") continue;  // MeanVFE has no parameters
    EXPECT_TRUE(names.count(n)) << n;
  }
  // The same detector by its config name.
  const nn::Detector by_name = nn::make_detector("pv_rcnn", lite_options().shared(), lite_options().parts());
  EXPECT_EQ(by_name->name(), "PVRCNN");
}

TEST(PVRCNN, LiteModelOverfitsOneFrameWithRefinedBoxes) {
  at::manual_seed(0);
  nn::PVRCNNOptions o = lite_options();
  nn::PostProcessingOptions post = o.shared().post_processing();
  post.score_thresh = 0.05;  // the refinement confidence of a car can sit low after one frame
  o.shared().post_processing(post);
  // Without dropout in the RoI head: overfitting one frame under dropout leaves a train / eval gap
  // that varies with the trajectory.
  nn::PVRCNNPartsOptions parts = o.parts();
  parts.roi_head.dropout(0.0);
  o.parts(parts);
  nn::PVRCNN model(o);
  at::Tensor gt;
  const nn::Batch batch = synthetic_frame(&gt);
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(3e-3));
  model->train();
  nn::WeightedLosses first, last;
  for (int step = 0; step < 150; ++step) {
    const nn::WeightedLosses l = nn::LossComposer().weigh(model->forward(batch).losses.source, false);
    ASSERT_TRUE(l.point.defined() && l.refine.defined());
    if (step == 0) first = l;
    last = l;
    opt.zero_grad();
    l.total().backward();
    opt.step();
  }
  auto v = [](const at::Tensor& t) { return t.item<double>(); };
  EXPECT_LT(v(last.cls + last.loc + last.dir), v(first.cls + first.loc + first.dir) / 10);
  EXPECT_LT(v(last.point), v(first.point) / 3) << "keypoint segmentation";
  EXPECT_LT(v(last.refine), v(first.refine) / 2) << "refinement residuals and corners";
  EXPECT_LT(v(last.iou), v(first.iou)) << "IoU-guided confidence (BCE on soft labels has an entropy floor)";
  const nn::DetectorOutput out = cars::settle_and_eval(model, batch);
  ASSERT_EQ(out.predictions.size(), 1u);
  const nn::FramePredictions& p = out.predictions[0];
  ASSERT_GE(p.boxes.size(0), 3) << "expected the three cars";
  const at::Tensor best = cars::best_iou_per_car(p, gt);
  // Eval mode reads BatchNorm's running statistics, gathered over the sampled training RoIs, on the
  // test proposals; on one frame how far they are off depends on the training trajectory (the
  // worst car's IoU ranged 0.59-0.80 over three seeds, the mean 0.72-0.83), so the bars are every
  // car found at 0.5 and a mean of 0.65; the training losses above fall by orders of magnitude.
  EXPECT_TRUE((best >= 0.5).all().item<bool>()) << "best 3-D IoU per car " << best;
  EXPECT_GE(best.mean().item<double>(), 0.65) << "best 3-D IoU per car " << best;
  // The NMS score is the refinement confidence.
  EXPECT_TRUE(at::allclose(p.scores, p.iou_scores));
}

TEST(PVRCNN, CheckpointRoundTripGivesIdenticalPredictions) {
  expect_checkpoint_round_trip([] { return nn::PVRCNN(lite_options()); }, synthetic_frame(nullptr),
                               "stal3d_pv_rcnn_ckpt.pt");
}

TEST(PVRCNN, LossTermsComePerDomainAndSfmFiltersTheRefinement) {
  at::manual_seed(3);
  nn::PVRCNN model(lite_options());
  model->train();
  const nn::DetectorOutput out = model->forward(two_domain_batch());
  for (const nn::DomainLossTerms* t : {&out.losses.source, &out.losses.target}) {
    ASSERT_TRUE(t->point_cls.defined() && t->refine_loc.defined() && t->refine_corner.defined());
    EXPECT_EQ(t->refine_loc.sizes(), (at::IntArrayRef{7}));
    EXPECT_GT(t->point_cls.item<double>(), 0.0);
    EXPECT_GT(t->refine_corner.item<double>(), 0.0) << "the frame's cars give foreground RoIs";
  }
  // STAL3D's target weights: no classification, sizes filtered.
  nn::DomainLossWeights sfm;
  sfm.cls_on = false;
  sfm.code_mask = nn::scale_filtered_code_weights();
  const nn::LossComposer composer({}, {}, sfm);
  const nn::WeightedLosses t = composer.weigh(out.losses.target, true);
  const at::Tensor r = out.losses.target.refine_loc;
  const double kept = (r[0] + r[1] + r[2] + r[6]).item<double>();
  EXPECT_NEAR(t.refine.item<double>(), kept, 1e-6) << "x, y, z, heading only, and no corner loss";
  EXPECT_EQ(t.point.item<double>(), 0.0) << "keypoint segmentation is classification";
  const nn::WeightedLosses s = composer.weigh(out.losses.source, false);
  EXPECT_NEAR(s.refine.item<double>(),
              (out.losses.source.refine_loc.sum() + out.losses.source.refine_corner).item<double>(), 1e-6);
  // The size outputs of the refinement get no gradient from the filtered target terms.
  const at::Tensor bias = model->roi_head->reg_layers->modules(false).back()->named_parameters()["bias"];
  t.total().backward();
  ASSERT_TRUE(bias.grad().defined());
  EXPECT_EQ(bias.grad().narrow(0, 3, 3).abs().sum().item<double>(), 0.0);
  EXPECT_GT(bias.grad().narrow(0, 0, 3).abs().sum().item<double>(), 0.0);
}

TEST(PVRCNN, FrameWithoutPointsInRangeKeepsTheBatchGoing) {
  at::manual_seed(4);
  nn::PVRCNN model(lite_options());
  nn::Batch b = two_domain_batch();
  // The second frame's points lie behind the sensor (x < 0), outside the range: no voxels either.
  at::Tensor behind = b.points[1].clone();
  behind.select(1, 0).mul_(-1).sub_(1);
  b.points[1] = behind;
  const at::Tensor first = b.coords.select(1, 0) == 0;
  b.voxels = b.voxels.index({first});
  b.num_points = b.num_points.index({first});
  b.coords = b.coords.index({first});
  model->eval();
  torch::NoGradGuard no_grad;
  const nn::DetectorOutput out = model->forward(b);
  ASSERT_EQ(out.predictions.size(), 2u);
  model->train();
  const nn::DetectorOutput train = model->forward(b);
  EXPECT_TRUE(std::isfinite(nn::LossComposer().total(train.losses).item<double>()));
}

TEST(PVRCNN, StageTimesNameThePointAndRefinementStages) {
  at::manual_seed(5);
  nn::PVRCNN model(lite_options());
  auto times = std::make_shared<nn::StageTimes>();
  model->stage_times = times;
  model->train();
  model->forward(synthetic_frame(nullptr));
  std::vector<std::string> names;
  for (const auto& [n, s] : times->forward) names.push_back(n);
  EXPECT_EQ(names, (std::vector<std::string>{"vfe", "sparse_tensor", "backbone_3d", "height_compression",
                                             "backbone_2d", "dense_head", "decode", "voxel_set_abstraction",
                                             "point_head", "assign_targets", "anchor_losses", "proposals_nms",
                                             "roi_sampling", "point_loss", "roi_head"}));
  times->clear();
  model->eval();
  torch::NoGradGuard no_grad;
  model->forward(synthetic_frame(nullptr));
  ASSERT_FALSE(times->forward.empty());
  EXPECT_EQ(times->forward.back().first, "post_processing");
}

TEST(PVRCNN, BadOptionsAndBatchesAreRefusedWithTheReason) {
  nn::PVRCNNOptions o = lite_options();
  nn::PVRCNNPartsOptions p = o.parts();
  p.voxel_sources[0].stage = 5;
  STAL3D_EXPECT_THROWS_WITH(nn::PVRCNN(nn::PVRCNNOptions(o.shared(), p)), "voxel source stage must be 1..4");
  nn::PVRCNN model(lite_options());
  nn::Batch b = synthetic_frame(nullptr);
  b.points.clear();
  model->eval();
  torch::NoGradGuard no_grad;
  STAL3D_EXPECT_THROWS_WITH(model->forward(b), "carries 0 point sets for 1 frames");
}

}  // namespace
}  // namespace stal3d::test
