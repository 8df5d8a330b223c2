#pragma once
// The detector tests' frame: points on the ground and on the visible faces of three cars in a
// 25.6 x 25.6 m range, voxelized for a 0.2 m grid, with the cars as ground truth.

#include <ATen/ATen.h>
#include <torch/utils.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <vector>

#include "stal3d/modules/detectors/detector.h"
#include "stal3d/modules/detectors/second_iou_options.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/ops/voxelize.h"

namespace stal3d::test::cars {

inline const std::vector<double> kRange{0, -12.8, -2, 25.6, 12.8, 2.8};
inline const std::vector<double> kVoxel{0.2, 0.2, 0.2};

// The small anchor detector the frame's tests train (one Car class, a quarter of the channels,
// one BEV block per level, 32 training RoIs), post-processing at score 0.3; each test adds its
// second stage's settings.
inline nn::SecondIoUOptions lite_trunk_options() {
  nn::AnchorClassConfig car{"Car", {{3.9, 1.6, 1.56}}, {0, 1.5708}, {-1.6}, 0.6, 0.45};
  nn::SecondIoUOptions o(4, kVoxel, kRange, {car});
  o.backbone_channels({8, 16, 32, 32}).backbone_out_channels(32);
  o.bev_layer_nums({1, 1}).bev_num_filters({32, 64}).bev_num_upsample_filters({64, 64});
  o.train_proposals({2000, 128, 0.8}).test_proposals({512, 50, 0.7});
  nn::RoiSamplerOptions sampler;
  sampler.roi_per_image = 32;
  o.roi_sampler(sampler);
  nn::PostProcessingOptions post;
  post.score_thresh = 0.3;
  o.post_processing(post);
  return o;
}

// A frame of points on the ground and on the visible faces of three cars.
inline nn::Batch synthetic_frame(at::Tensor* gt_out) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  const std::vector<std::array<double, 7>> cars = {
      {8.0, -3.0, -0.82, 4.0, 1.7, 1.56, 0.2}, {15.0, 4.0, -0.8, 4.4, 1.8, 1.6, -1.4}, {20.0, -6.0, -0.85, 3.8, 1.6, 1.5, 3.0}};
  std::vector<float> pts;
  for (int i = 0; i < 6000; ++i) {  // ground at z = -1.6
    pts.insert(pts.end(), {static_cast<float>(25.6 * u(rng)), static_cast<float>(25.6 * u(rng) - 12.8), -1.6f, 0.1f});
  }
  for (const auto& c : cars) {
    const double cs = std::cos(c[6]), sn = std::sin(c[6]);
    for (int i = 0; i < 900; ++i) {
      // Uniform on the box surface minus the bottom face.
      double lx = (u(rng) - 0.5) * c[3], ly = (u(rng) - 0.5) * c[4], lz = (u(rng) - 0.5) * c[5];
      const int face = static_cast<int>(u(rng) * 5);
      if (face == 0) lz = c[5] / 2;
      if (face == 1) lx = c[3] / 2;
      if (face == 2) lx = -c[3] / 2;
      if (face == 3) ly = c[4] / 2;
      if (face == 4) ly = -c[4] / 2;
      pts.insert(pts.end(), {static_cast<float>(c[0] + lx * cs - ly * sn), static_cast<float>(c[1] + lx * sn + ly * cs),
                             static_cast<float>(c[2] + lz), 0.5f});
    }
  }
  const at::Tensor points = at::tensor(pts).reshape({-1, 4});
  auto [voxels, coords, num] = ops::voxelize(points, kVoxel, kRange, 5, 20000);
  nn::Batch b;
  b.voxels = voxels;
  b.num_points = num;
  b.coords = at::cat({at::zeros({coords.size(0), 1}, at::kInt), coords}, 1);
  b.batch_size = 1;
  b.points = {points};
  std::vector<double> flat;
  for (const auto& c : cars) flat.insert(flat.end(), c.begin(), c.end());
  const at::Tensor gt = at::tensor(flat, at::kDouble).reshape({1, 3, 7}).to(at::kFloat);
  b.gt_boxes = gt;
  b.gt_classes = at::ones({1, 3}, at::kLong);
  b.is_target = at::zeros({1}, at::kBool);
  if (gt_out) *gt_out = gt[0];
  return b;
}

// A trained model's eval output on `batch` after `settle` training-mode passes without gradients,
// which settle BatchNorm's running statistics (momentum 0.01) on the frame.
template <typename Holder>
nn::DetectorOutput settle_and_eval(Holder& model, const nn::Batch& batch, int settle = 300) {
  torch::NoGradGuard no_grad;
  model->train();
  for (int i = 0; i < settle; ++i) model->forward(batch);
  model->eval();
  return model->forward(batch);
}

// The best 3-D IoU of the first `top` predicted boxes (all when top <= 0) with each car of gt [3, 7].
inline at::Tensor best_iou_per_car(const nn::FramePredictions& p, const at::Tensor& gt, int64_t top = 0) {
  const at::Tensor boxes = top > 0 ? p.boxes.narrow(0, 0, std::min<int64_t>(top, p.boxes.size(0))) : p.boxes;
  return std::get<0>(ops::boxes_iou_3d(boxes.contiguous(), gt.contiguous()).max(0));
}

}  // namespace stal3d::test::cars
