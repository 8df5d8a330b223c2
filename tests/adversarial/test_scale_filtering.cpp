// The Scale Filtering Module on a tiny SECOND-IoU, through the loss weights it sets: with size
// filtering the box-size channels of the regression output get exactly no gradient, per domain as
// configured, and target samples without the classification term send no gradient into their
// class logits.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/csrc/autograd/autograd.h>

#include <array>
#include <random>

#include "stal3d/config/adversarial_config.h"
#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "stal3d/ops/voxelize.h"
#include "support.h"

namespace stal3d::test {
namespace {

const std::vector<double> kRange{0, -12.8, -2, 25.6, 12.8, 2.8};
const std::vector<double> kVoxel{0.2, 0.2, 0.2};

nn::SecondIoUOptions tiny_options() {
  nn::AnchorClassConfig car{"Car", {{3.9, 1.6, 1.56}}, {0, 1.5708}, {-1.6}, 0.6, 0.45};
  nn::SecondIoUOptions o(4, kVoxel, kRange, {car});
  o.backbone_channels({4, 8, 8, 8}).backbone_out_channels(8);
  o.bev_layer_nums({1, 1}).bev_num_filters({8, 16}).bev_num_upsample_filters({16, 16});
  o.roi_shared_fc({16, 16}).roi_iou_fc({16, 16});
  o.train_proposals({512, 64, 0.8}).test_proposals({256, 20, 0.7});
  nn::RoiSamplerOptions sampler;
  sampler.roi_per_image = 16;
  o.roi_sampler(sampler);
  return o;
}

using Car = std::array<double, 7>;

// Points on the ground and on the visible faces of the cars, voxelised, batch index `b` prepended.
void add_frame(int64_t b, const std::vector<Car>& cars, unsigned seed, std::vector<at::Tensor>& voxels,
               std::vector<at::Tensor>& num, std::vector<at::Tensor>& coords) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<float> pts;
  for (int i = 0; i < 3000; ++i) {
    pts.insert(pts.end(), {static_cast<float>(25.6 * u(rng)), static_cast<float>(25.6 * u(rng) - 12.8), -1.6f, 0.1f});
  }
  for (const Car& c : cars) {
    const double cs = std::cos(c[6]), sn = std::sin(c[6]);
    for (int i = 0; i < 600; ++i) {
      double lx = (u(rng) - 0.5) * c[3], ly = (u(rng) - 0.5) * c[4], lz = (u(rng) - 0.5) * c[5];
      const int face = static_cast<int>(u(rng) * 3);
      if (face == 0) lz = c[5] / 2;
      if (face == 1) lx = c[3] / 2;
      if (face == 2) ly = -c[4] / 2;
      pts.insert(pts.end(), {static_cast<float>(c[0] + lx * cs - ly * sn), static_cast<float>(c[1] + lx * sn + ly * cs),
                             static_cast<float>(c[2] + lz), 0.5f});
    }
  }
  auto [v, c, n] = ops::voxelize(at::tensor(pts).reshape({-1, 4}), kVoxel, kRange, 5, 20000);
  voxels.push_back(v);
  num.push_back(n);
  coords.push_back(at::cat({at::full({c.size(0), 1}, b, at::kInt), c}, 1));
}

// Two frames, two cars each; `is_target` per frame.
nn::Batch two_frames(std::vector<bool> is_target) {
  const std::vector<std::vector<Car>> cars = {{{8.0, -3.0, -0.82, 4.0, 1.7, 1.56, 0.2}, {16.0, 4.0, -0.8, 4.4, 1.8, 1.6, -1.4}},
                                              {{12.0, 5.0, -0.85, 3.6, 1.5, 1.5, 1.2}, {20.0, -6.0, -0.8, 4.2, 1.7, 1.6, 3.0}}};
  std::vector<at::Tensor> voxels, num, coords;
  std::vector<double> flat;
  for (int64_t b = 0; b < 2; ++b) {
    add_frame(b, cars[b], 11 + b, voxels, num, coords);
    for (const Car& c : cars[b]) flat.insert(flat.end(), c.begin(), c.end());
  }
  nn::Batch batch;
  batch.voxels = at::cat(voxels);
  batch.num_points = at::cat(num);
  batch.coords = at::cat(coords);
  batch.batch_size = 2;
  batch.gt_boxes = at::tensor(flat, at::kDouble).reshape({2, 2, 7}).to(at::kFloat);
  batch.gt_classes = at::ones({2, 2}, at::kLong);
  batch.is_target = at::tensor(std::vector<int64_t>(is_target.begin(), is_target.end())).to(at::kBool);
  return batch;
}

// The tiny detector and the loss weights an SFM block sets.
struct Filtered {
  nn::SecondIoU model{nullptr};
  nn::LossComposer losses;
  at::Tensor total(const nn::Batch& batch) { return losses.total(model->forward(batch).losses); }
};

Filtered model_with(const std::string& sfm_json, nn::DetectionLossWeights weights = {},
                    const nn::SecondIoUOptions& o = tiny_options()) {
  const config::SfmConfig sfm = config::parse_sfm_config(nlohmann::json::parse(sfm_json), "sfm.json");
  Filtered f;
  f.losses = nn::LossComposer(weights);
  config::apply_sfm(sfm.source, f.losses.domain(false));
  config::apply_sfm(sfm.target, f.losses.domain(true));
  at::manual_seed(0);
  f.model = nn::SecondIoU(o);
  f.model->train();
  return f;
}

// max |grad| of the regression conv's output channels per code component (x, ..., heading),
// over every anchor and input channel, weight and bias together.
std::array<double, 7> box_grad_per_component(Filtered& f, const nn::Batch& batch) {
  nn::SecondIoU& model = f.model;
  model->zero_grad();
  f.total(batch).backward();
  const at::Tensor wg = model->dense_head->conv_box->weight.grad().abs().flatten(1).amax(1);  // [A * 7]
  const at::Tensor bg = model->dense_head->conv_box->bias.grad().abs();
  const at::Tensor per = at::maximum(wg, bg).view({-1, 7}).amax(0);
  std::array<double, 7> out;
  for (int c = 0; c < 7; ++c) out[c] = per[c].item<double>();
  return out;
}

const char* kStal3dSfm = R"({"source": {"size_filter": true}, "target": {"cls": false, "size_filter": true}})";

TEST(ScaleFiltering, SizeChannelsGetNoGradientInEitherDomain) {
  Filtered model = model_with(kStal3dSfm);
  for (const auto& domains : {std::vector<bool>{false, false}, std::vector<bool>{true, true}, std::vector<bool>{false, true}}) {
    const auto g = box_grad_per_component(model, two_frames(domains));
    for (int c : {3, 4, 5}) EXPECT_EQ(g[c], 0.0) << "size component " << c << " target " << domains[0] << domains[1];
    for (int c : {0, 1, 2, 6}) EXPECT_GT(g[c], 0.0) << "component " << c << " must still train";
  }
}

TEST(ScaleFiltering, FilteringFollowsTheDomainSwitch) {
  // Source filtered, target not: only target samples train the sizes.
  Filtered model = model_with(R"({"source": {"size_filter": true}})");
  const auto src = box_grad_per_component(model, two_frames({false, false}));
  const auto tgt = box_grad_per_component(model, two_frames({true, true}));
  for (int c : {3, 4, 5}) {
    EXPECT_EQ(src[c], 0.0) << c;
    EXPECT_GT(tgt[c], 0.0) << c;
  }
  // reg false: no regression gradient at all for that domain.
  Filtered no_reg = model_with(R"({"target": {"reg": false}})");
  const auto none = box_grad_per_component(no_reg, two_frames({true, true}));
  for (int c = 0; c < 7; ++c) EXPECT_EQ(none[c], 0.0) << c;
}

TEST(ScaleFiltering, LossCodeWeightsCombineWithDomainMasks) {
  nn::DetectionLossWeights weights;
  weights.code = {0, 1, 1, 1, 1, 1, 1};  // x off in the loss itself
  Filtered model = model_with(R"({"target": {"size_filter": true}})", weights);
  const auto g = box_grad_per_component(model, two_frames({true, true}));
  for (int c : {0, 3, 4, 5}) EXPECT_EQ(g[c], 0.0) << c;
  for (int c : {1, 2, 6}) EXPECT_GT(g[c], 0.0) << c;
}

TEST(ScaleFiltering, TargetSamplesProduceNoClassificationGradient) {
  Filtered model = model_with(kStal3dSfm);
  const nn::Batch batch = two_frames({false, true});
  const nn::DetectorOutput out = model.model->forward(batch);
  const at::Tensor g = torch::autograd::grad({model.losses.total(out.losses)}, {out.cls_map})[0];  // [2, A * C, H, W]
  EXPECT_EQ(g[1].abs().max().item<double>(), 0.0) << "target sample";
  EXPECT_GT(g[0].abs().max().item<double>(), 0.0) << "source sample";
  // A target-only batch has no classification term at all, and the class conv gets no gradient.
  model.model->zero_grad();
  const nn::DetectorOutput t = model.model->forward(two_frames({true, true}));
  const nn::WeightedLosses w = model.losses.weigh(t.losses.target, true);
  EXPECT_EQ(w.cls.item<double>(), 0.0);
  EXPECT_GT(t.losses.target.cls.item<double>(), 0.0) << "the detector still reports the unweighted term";
  model.losses.total(t.losses).backward();
  const at::Tensor wg = model.model->dense_head->conv_cls->weight.grad();
  EXPECT_TRUE(!wg.defined() || wg.abs().max().item<double>() == 0.0);
  EXPECT_GT(w.loc.item<double>(), 0.0);
}

}  // namespace
}  // namespace stal3d::test
