// The whole SECOND-IoU detector: it overfits one small frame, its predictions survive a
// checkpoint round trip, and eval mode returns per-frame predictions.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/optim/adam.h>
#include <torch/serialize.h>
#include <torch/utils.h>

#include <chrono>
#include <filesystem>
#include <random>

#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "stal3d/ops/cpu_features.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/ops/voxelize.h"
#include "modules/checkpoint_round_trip.h"
#include "modules/synthetic_cars.h"
#include "support.h"

namespace stal3d::test {
namespace {

using cars::synthetic_frame;

nn::SecondIoUOptions lite_options() {
  nn::SecondIoUOptions o = cars::lite_trunk_options();
  o.roi_shared_fc({64, 64}).roi_iou_fc({64, 64});
  nn::PostProcessingOptions post = o.post_processing();
  post.score_type = "cls";
  o.post_processing(post);
  return o;
}

TEST(SecondIoU, LiteModelOverfitsOneFrame) {
  at::manual_seed(0);
  nn::SecondIoU model(lite_options());
  at::Tensor gt;
  const nn::Batch batch = synthetic_frame(&gt);
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(3e-3));
  model->train();
  double first = 0, last = 0, first_iou = 0, last_iou = 0;
  for (int step = 0; step < 200; ++step) {
    const nn::WeightedLosses l = nn::LossComposer().weigh(model->forward(batch).losses.source, false);
    const at::Tensor rpn = l.cls + l.loc + l.dir;
    if (step == 0) {
      first = rpn.item<double>();
      first_iou = l.iou.item<double>();
    }
    last = rpn.item<double>();
    last_iou = l.iou.item<double>();
    opt.zero_grad();
    l.total().backward();
    opt.step();
  }
  EXPECT_LT(last, first / 10) << "dense-head loss " << first << " -> " << last;
  // BCE on soft IoU targets has an entropy floor; it must still fall.
  EXPECT_LT(last_iou, first_iou) << "IoU loss " << first_iou << " -> " << last_iou;
  const nn::DetectorOutput out = cars::settle_and_eval(model, batch);
  ASSERT_EQ(out.predictions.size(), 1u);
  ASSERT_GE(out.predictions[0].boxes.size(0), 3) << "expected the three cars";
  const at::Tensor best = cars::best_iou_per_car(out.predictions[0], gt, 3);
  EXPECT_TRUE((best >= 0.7).all().item<bool>()) << "best 3-D IoU per car " << best;
  EXPECT_EQ(out.spatial_features_2d.sizes(), (at::IntArrayRef{1, 128, 16, 16}));
  EXPECT_EQ(out.cls_map.sizes(), (at::IntArrayRef{1, 2, 16, 16}));
}

TEST(SecondIoU, CheckpointRoundTripGivesIdenticalPredictions) {
  expect_checkpoint_round_trip([] { return nn::SecondIoU(lite_options()); }, synthetic_frame(nullptr),
                               "stal3d_second_iou_ckpt.pt");
}

// The stage clocks name every stage in the order it runs and account for the whole pass.
TEST(SecondIoU, StageTimesCoverForwardAndBackward) {
  at::manual_seed(3);
  nn::SecondIoU model(lite_options());
  const nn::Batch batch = synthetic_frame(nullptr);
  auto times = std::make_shared<nn::StageTimes>();
  model->stage_times = times;
  model->train();
  const auto t0 = std::chrono::steady_clock::now();
  const at::Tensor loss = nn::LossComposer().total(model->forward(batch).losses);
  const auto t1 = std::chrono::steady_clock::now();
  times->begin_backward();
  loss.backward();
  times->end_backward("backbone_3d_and_compression");
  const auto t2 = std::chrono::steady_clock::now();
  std::vector<std::string> names;
  double forward = 0, backward = 0;
  for (const auto& [n, s] : times->forward) {
    names.push_back(n);
    EXPECT_GE(s, 0.0) << n;
    forward += s;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"vfe", "sparse_tensor", "backbone_3d", "height_compression", "backbone_2d",
                                             "dense_head", "decode", "assign_targets", "anchor_losses",
                                             "proposals_nms", "roi_sampling", "roi_head"}));
  names.clear();
  for (const auto& [n, s] : times->backward) {
    names.push_back(n);
    backward += s;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"heads_and_losses", "backbone_2d", "backbone_3d_and_compression"}));
  const double wall_f = std::chrono::duration<double>(t1 - t0).count();
  const double wall_b = std::chrono::duration<double>(t2 - t1).count();
  EXPECT_LE(forward, wall_f + 1e-6);
  EXPECT_GT(forward, 0.9 * wall_f);
  EXPECT_LE(backward, wall_b + 1e-6);
  EXPECT_GT(backward, 0.9 * wall_b);
  EXPECT_NE(nn::StageTimes::format(times->forward).find("backbone_2d"), std::string::npos);

  // Inference: the proposal and post-processing stages instead of the losses; no backward hooks.
  times->clear();
  model->eval();
  {
    torch::NoGradGuard no_grad;
    model->forward(batch);
  }
  ASSERT_FALSE(times->forward.empty());
  EXPECT_EQ(times->forward.back().first, "roi_head_and_post_processing");
  EXPECT_TRUE(times->backward.empty());
}

TEST(SecondIoU, DaConfigurationShapes) {
  // Grid 1504 x 1504 x 40 -> sparse shape 41 x 1504 x 1504 -> 2 x 188 x 188 -> BEV 256 -> 512 x 188 x 188.
  nn::AnchorClassConfig car{"Car", {{4.2, 2.0, 1.6}}, {0, 1.57}, {0}, 0.55, 0.40};
  nn::SecondIoU da(nn::SecondIoUOptions(3, {0.1, 0.1, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, {car}));
  EXPECT_EQ(da->grid_size(), (std::vector<int64_t>{1504, 1504, 40}));
  EXPECT_EQ(da->backbone_3d->options.sparse_shape(), (std::vector<int64_t>{41, 1504, 1504}));
  EXPECT_EQ(da->backbone_3d->output_shape(), (std::vector<int64_t>{2, 188, 188}));
  EXPECT_EQ(da->backbone_2d->options.input_channels(), 256);
  EXPECT_EQ(da->backbone_2d->output_channels(), 512);
  EXPECT_EQ(da->dense_head->anchors.size(0), 70688);
  EXPECT_EQ(da->roi_head->options.pool().downsample, 8);
  STAL3D_EXPECT_THROWS_WITH(nn::SecondIoU(nn::SecondIoUOptions(3, {0.3, 0.3, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, {car})),
                            "divisible by the BEV stride 8");
}

}  // namespace
}  // namespace stal3d::test

namespace stal3d::test {
namespace {

double relative_error(const at::Tensor& got, const at::Tensor& want) {
  return ((got.to(at::kDouble) - want.to(at::kDouble)).norm() / want.to(at::kDouble).norm()).item<double>();
}

void copy_weights(const torch::nn::Module& from, torch::nn::Module& to) {
  torch::NoGradGuard no_grad;
  const auto params = to.named_parameters(), buffers = to.named_buffers();
  for (const auto& p : from.named_parameters()) params[p.key()].copy_(p.value());
  for (const auto& b : from.named_buffers()) buffers[b.key()].copy_(b.value());
}

// The whole detector in BF16 (precision.h): every output it hands on is FP32, the losses and the
// gradients stay near the FP32 ones, the weights and their Adam state stay FP32, and the same
// weights give nearly the same predictions in both precisions.
TEST(SecondIoU, Bf16TrainsFp32WeightsAndHandsOnFp32Outputs) {
  if (!ops::cpu_has_avx512_bf16()) GTEST_SKIP() << "bf16 needs AVX512-BF16 (this CPU: " << ops::cpu_feature_summary() << ")";
  at::manual_seed(3);
  nn::SecondIoU fp32(lite_options());
  nn::SecondIoUOptions o = lite_options();
  o.precision(nn::Precision::kBFloat16);
  nn::SecondIoU bf16(o);
  copy_weights(*fp32, *bf16);
  const nn::Batch batch = synthetic_frame(nullptr);
  fp32->train();
  bf16->train();
  // The RoI sampler draws from the global generator: the same seed gives both the same RoIs.
  at::manual_seed(4);
  const nn::DetectorOutput a_out = fp32->forward(batch);
  at::manual_seed(4);
  const nn::DetectorOutput b_out = bf16->forward(batch);
  const nn::WeightedLosses a = nn::LossComposer().weigh(a_out.losses.source, false);
  const nn::WeightedLosses b = nn::LossComposer().weigh(b_out.losses.source, false);
  for (const at::Tensor& t : {b_out.spatial_features_2d, b_out.cls_map, b_out.cls_preds, b_out.box_preds,
                              b_out.losses.source.cls, b_out.losses.source.loc, b_out.losses.source.dir,
                              b_out.losses.source.iou})
    EXPECT_EQ(t.scalar_type(), at::kFloat);
  EXPECT_LT(relative_error(b_out.spatial_features_2d, a_out.spatial_features_2d), 0.03);
  for (auto [name, la, lb] : {std::tuple{"cls", a.cls, b.cls}, {"loc", a.loc, b.loc},
                              {"dir", a.dir, b.dir}, {"iou", a.iou, b.iou}})
    EXPECT_NEAR(lb.item<double>(), la.item<double>(), 0.02 * std::abs(la.item<double>()) + 1e-4) << name;
  // The dense-head losses only: the IoU loss depends on which proposals survive NMS, a discrete
  // choice that rounding may change, and its gradients would differ for that reason alone.
  (a.cls + a.loc + a.dir).backward();
  (b.cls + b.loc + b.dir).backward();
  // The reference for the gradients: the FP32 model with only its weights rounded to BF16. Through
  // the ReLUs of the two backbones (~30 layers) a perturbation of BF16's size moves the gradients
  // of this untrained network by up to ~50 % (test_precision.cpp says why); BF16, which also
  // rounds the activations, must stay within the same order. Measured here: 0.8-1.9 times it.
  nn::SecondIoU nudged(lite_options());
  copy_weights(*fp32, *nudged);
  {
    torch::NoGradGuard no_grad;
    for (auto& p : nudged->parameters()) p.copy_(p.to(at::kBFloat16).to(at::kFloat));
  }
  nudged->train();
  at::manual_seed(4);
  const nn::WeightedLosses n = nn::LossComposer().weigh(nudged->forward(batch).losses.source, false);
  (n.cls + n.loc + n.dir).backward();
  const auto pn = nudged->named_parameters();
  const auto pa = fp32->named_parameters(), pb = bf16->named_parameters();
  for (const auto& p : pa) {
    const at::Tensor& ga = p.value().grad();
    const at::Tensor& gb = pb[p.key()].grad();
    if (!ga.defined()) continue;  // the IoU stage
    ASSERT_TRUE(gb.defined()) << p.key();
    EXPECT_EQ(gb.scalar_type(), at::kFloat) << p.key();
    if (ga.norm().item<double>() > 1e-6) {
      const double sensitivity = relative_error(pn[p.key()].grad(), ga);
      EXPECT_LT(relative_error(gb, ga), 2.5 * sensitivity + 0.01) << p.key() << " (nudged FP32: " << sensitivity << ")";
      EXPECT_LT(relative_error(gb, ga), 0.75) << p.key() << ": a wrong kernel gives errors of order 1";
    }
  }
  torch::optim::Adam opt(bf16->parameters(), torch::optim::AdamOptions(1e-3));
  opt.step();
  for (const auto& p : bf16->parameters()) EXPECT_EQ(p.scalar_type(), at::kFloat);

  // Inference from the same weights: the BF16 boxes overlap the FP32 ones.
  fp32->eval();
  bf16->eval();
  torch::NoGradGuard no_grad;
  at::manual_seed(5);
  fp32->train();
  for (int i = 0; i < 5; ++i) fp32->forward(batch);  // some running statistics
  fp32->eval();
  copy_weights(*fp32, *bf16);
  const auto ea = fp32->forward(batch).predictions.at(0), eb = bf16->forward(batch).predictions.at(0);
  EXPECT_EQ(eb.boxes.scalar_type(), at::kFloat);
  EXPECT_EQ(eb.scores.scalar_type(), at::kFloat);
  ASSERT_EQ(ea.boxes.size(0), eb.boxes.size(0)) << "the same detections survive the score threshold";
  if (ea.boxes.size(0) > 0) {
    const at::Tensor iou = ops::boxes_iou_3d(ea.boxes.contiguous(), eb.boxes.contiguous());
    EXPECT_TRUE((std::get<0>(iou.max(1)) > 0.9).all().item<bool>()) << iou;
    EXPECT_LT((std::get<0>(ea.scores.sort()) - std::get<0>(eb.scores.sort())).abs().max().item<double>(), 0.05);
  }
}

}  // namespace
}  // namespace stal3d::test
