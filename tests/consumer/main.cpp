// Uses the installed headers and libraries the way embedding LibTorch code would: an op, and a
// detector built by name whose unweighted loss terms the loss composer weighs and backpropagates.
#include <ATen/ATen.h>

#include <cmath>
#include <iostream>

#include <stal3d/common/runtime.h>
#include <stal3d/modules/detectors/detector_factory.h>
#include <stal3d/modules/losses/loss_composer.h>
#include <stal3d/ops/ops.h>
#include <stal3d/version.h>

namespace {

// A tiny SECOND-IoU over a 25.6 m x 25.6 m range.
stal3d::nn::SecondIoUOptions tiny_detector() {
  stal3d::nn::AnchorClassConfig car{"Car", {{3.9, 1.6, 1.56}}, {0, 1.5708}, {-1.6}, 0.6, 0.45};
  stal3d::nn::SecondIoUOptions o(3, {0.2, 0.2, 0.2}, {0, -12.8, -2, 25.6, 12.8, 2.8}, {car});
  o.backbone_channels({4, 8, 8, 8}).backbone_out_channels(8);
  o.bev_layer_nums({1, 1}).bev_num_filters({8, 16}).bev_num_upsample_filters({16, 16});
  o.roi_shared_fc({16, 16}).roi_iou_fc({16, 16});
  return o;
}

// One frame: ground points and the points of one car, voxelised.
stal3d::nn::Batch one_frame() {
  at::manual_seed(0);
  const at::Tensor ground = at::rand({4000, 3}) * at::tensor({25.6, 25.6, 0.0}) + at::tensor({0.0, -12.8, -1.6});
  const at::Tensor car = at::rand({800, 3}) * at::tensor({3.9, 1.6, 1.5}) + at::tensor({8.0, -0.8, -1.6});
  const at::Tensor points = at::cat({ground, car}).to(at::kFloat);
  auto [voxels, coords, num_points] = stal3d::ops::voxelize(points, {0.2, 0.2, 0.2}, {0, -12.8, -2, 25.6, 12.8, 2.8}, 5, 20000);
  stal3d::nn::Batch b;
  b.voxels = voxels;
  b.num_points = num_points;
  b.coords = at::cat({at::zeros({coords.size(0), 1}, at::kInt), coords}, 1);
  b.gt_boxes = at::tensor({9.95f, 0.0f, -0.85f, 3.9f, 1.6f, 1.5f, 0.0f}).reshape({1, 1, 7});
  b.gt_classes = at::ones({1, 1}, at::kLong);
  return b;
}

}  // namespace

int main() {
  stal3d::init_runtime({});
  const at::Tensor a = at::tensor({0.0, 0.0, 0.0, 4.0, 2.0, 1.0, 0.0}, at::kDouble).reshape({1, 7});
  const at::Tensor b = at::tensor({1.0, 0.0, 0.0, 4.0, 2.0, 1.0, 0.0}, at::kDouble).reshape({1, 7});
  const double iou = stal3d::ops::boxes_iou_bev(a, b).item<double>();
  std::cout << "stal3d " << STAL3D_VERSION_STRING << " iou " << iou << "\n";
  if (std::fabs(iou - 0.6) > 1e-9) return 1;

  stal3d::nn::Detector detector = stal3d::nn::make_detector("second_iou", tiny_detector());
  detector->train();
  const stal3d::nn::LossComposer losses;  // the paper's weights
  const at::Tensor loss = losses.total(detector->forward(one_frame()).losses);
  loss.backward();
  double grad = 0;
  for (const at::Tensor& p : detector->parameters())
    if (p.grad().defined()) grad += p.grad().abs().sum().item<double>();
  std::cout << "detector loss " << loss.item<double>() << " gradient mass " << grad << "\n";
  return std::isfinite(loss.item<double>()) && loss.item<double>() > 0 && grad > 0 ? 0 : 1;
}
