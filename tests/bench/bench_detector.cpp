// Whole-detector figures: SECOND-IoU with the OpenPCDet KITTI config on the real KITTI frame of the
// sparse-convolution benchmark (wedge x > 0, |y| < x), inference and one training step in FP32 and
// in BF16 side by side (the same weights), with the FLOPs counted from the layer shapes and the
// achieved fraction of a dense GEMM of the same precision; then the training throughput of the
// lite and the paper-table benchmark's models in both precisions.

#include <ATen/ATen.h>
#include <torch/utils.h>

#include <chrono>
#include <functional>
#include <tuple>
#include <iomanip>
#include <iostream>
#include <memory>

#include "bench_groups.h"
#include "bench_util.h"
#include "gemm_peak.h"
#include "kitti_frame_batch.h"
#include "stage_breakdown.h"
#include "stal3d/config/model_config.h"
#include "stal3d/modules/common/precision.h"
#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "stal3d/ops/cpu_features.h"
#include "stal3d/ops/ops.h"
#include "stal3d/trainers/optim/one_cycle.h"

namespace stal3d::bench {
namespace {

// 2 * Cin * Cout * k * k * H * W over the BEV backbone and the 1x1 heads.
double dense_gflop(const nn::SecondIoUImpl& m) {
  const auto& o = m.options;
  const std::vector<int64_t> s = m.backbone_3d->output_shape();
  double h = static_cast<double>(s[1]), w = static_cast<double>(s[2]);
  int64_t in = m.backbone_2d->options.input_channels();
  double flop = 0;
  double h0 = h, w0 = w;
  for (size_t i = 0; i < o.bev_layer_nums().size(); ++i) {
    const int64_t f = o.bev_num_filters()[i];
    h = std::floor((h + 2 - 3) / o.bev_layer_strides()[i]) + 1;
    w = std::floor((w + 2 - 3) / o.bev_layer_strides()[i]) + 1;
    flop += 2.0 * in * f * 9 * h * w + o.bev_layer_nums()[i] * 2.0 * f * f * 9 * h * w;
    const double up = o.bev_upsample_strides()[i];
    flop += 2.0 * f * o.bev_num_upsample_filters()[i] * up * up * h * w;  // deconv k = stride
    in = f;
  }
  const int64_t c = m.backbone_2d->output_channels();
  const int64_t a = m.dense_head->num_anchors_per_location();
  flop += 2.0 * c * a * (m.dense_head->num_class() + 7 + 2) * h0 * w0;
  return flop / 1e9;
}

// Training frames per second of the lite model (the demo's) and of the paper-table benchmark's
// (configs/models/second_iou_bench.json), batch 4 as in configs/experiments/paper/base, on the
// KITTI frame cropped to their range, in both precisions: the figure that sets the benchmark's cost. The frame and its mirror images stand
// in for four frames; loading is left out (the loader's workers overlap it with the step).
void bench_training_throughput(Report& report, const std::string& name, const at::Tensor& points, bool bf16_ok) {
  const auto cfg = config::load_model_config(std::string(STAL3D_SOURCE_DIR) + "/configs/models/" + name + ".json");
  const auto& range = cfg.model.point_cloud_range();
  at::Tensor xyz = points.narrow(1, 0, 3).clone();
  xyz.select(1, 2).add_(-0.3);  // the frame's ground to the benchmark domains' (z about -1.6 after their shift)
  nn::Batch batch;
  std::vector<at::Tensor> voxels, coords, nums;
  for (int64_t b = 0; b < 4; ++b) {
    at::Tensor f = xyz.clone();
    if (b % 2 == 1) f.select(1, 1).neg_();
    auto [v, c, n] = ops::voxelize(f.contiguous(), cfg.model.voxel_size(), range, cfg.voxelization.max_points_per_voxel,
                                   cfg.voxelization.max_voxels_train);
    voxels.push_back(v);
    nums.push_back(n);
    coords.push_back(at::cat({at::full({c.size(0), 1}, b, at::kInt), c}, 1));
  }
  batch.voxels = at::cat(voxels);
  batch.num_points = at::cat(nums);
  batch.coords = at::cat(coords);
  batch.batch_size = 4;
  // Two cars per frame where the anchors can match them.
  const at::Tensor car = at::tensor({12.f, 2.f, -0.8f, 3.9f, 1.6f, 1.56f, 0.3f, 25.f, -6.f, -0.8f, 4.2f, 1.7f, 1.5f, 1.8f})
                             .reshape({1, 2, 7});
  batch.gt_boxes = car.expand({4, 2, 7}).contiguous();
  batch.gt_classes = at::ones({4, 2}, at::kLong);
  nn::SecondIoU model(cfg.model);
  model->train();
  trainers::OneCycleOptions oc;
  oc.total_steps = 1000;
  trainers::AdamOneCycle opt(model->parameters(), oc);
  int64_t step = 0;
  auto train = [&](nn::Precision precision) {
    model->options.precision(precision);
    opt.zero_grad();
    nn::LossComposer().total(model->forward(batch).losses).backward();
    opt.step(step++);
  };
  double ms[2] = {0, 0};
  if (bf16_ok) {
    std::tie(ms[0], ms[1]) = paired_median_ms([&] { train(nn::Precision::kFloat32); },
                                              [&] { train(nn::Precision::kBFloat16); }, 9, 2);
  } else {
    ms[0] = median_ms([&] { train(nn::Precision::kFloat32); }, 9, 2);
  }
  const double fps[2] = {4.0 / (ms[0] * 1e-3), bf16_ok ? 4.0 / (ms[1] * 1e-3) : 0.0};
  std::cerr << "# " << name << ", batch 4: " << batch.voxels.size(0) << " voxels in all\n";
  report.add(name + "_train_frames_per_s_fp32", fps[0], "frames/s", 0);
  if (bf16_ok) {
    report.add(name + "_train_frames_per_s_bf16", fps[1], "frames/s", 0);
    report.add(name + "_train_bf16_speedup", fps[1] / fps[0], "x", 1.0);
  }
}

}  // namespace

void bench_detector(Report& report, const std::string& frame) {
  const auto cfg = config::load_model_config(std::string(STAL3D_SOURCE_DIR) + "/configs/models/second_iou_kitti.json");
  const at::Tensor wedge = kitti_wedge_points(frame);
  const nn::Batch batch = kitti_frame_batch(frame, cfg);

  nn::SecondIoU model(cfg.model);
  const double bev_gflop = dense_gflop(*model);
  const double gflop = bev_gflop + 7.74;  // + the sparse backbone on this frame (sparse group)
  trainers::OneCycleOptions oc;
  oc.total_steps = 1000;
  trainers::AdamOneCycle opt(model->parameters(), oc);
  int64_t step = 0;
  const bool bf16_ok = ops::cpu_has_avx512_bf16();
  if (!bf16_ok) std::cerr << "# detector: no AVX512-BF16 on this CPU (" << ops::cpu_feature_summary() << "): FP32 only\n";
  // The dense BEV backbone's input: the map the sparse part makes of this frame.
  at::Tensor dense;
  {
    torch::NoGradGuard no_grad;
    model->eval();
    const std::vector<int64_t> g = model->grid_size();
    const at::Tensor features = model->vfe->forward(batch.voxels, batch.num_points);
    dense = model->map_to_bev->forward(model->backbone_3d->forward(
        nn::SparseTensor::from_unsorted(features, batch.coords, {g[2] + 1, g[1], g[0]}, 1)));
  }
  auto infer = [&](nn::Precision precision) {
    model->options.precision(precision);
    model->eval();
    torch::NoGradGuard no_grad;
    model->forward(batch);
  };
  auto train = [&](nn::Precision precision) {
    model->options.precision(precision);
    model->train();
    opt.zero_grad();
    nn::LossComposer().total(model->forward(batch).losses).backward();
    opt.step(step++);
  };
  auto bev = [&](nn::Precision precision) {
    model->eval();
    torch::NoGradGuard no_grad;
    nn::LowerPrecisionScope lower(precision);
    model->backbone_2d->forward(dense);
  };
  // FP32 and BF16 alternate, so that a drift of the machine's speed hits both alike.
  double infer_ms[2] = {0, 0}, train_ms[2] = {0, 0}, bev_ms[2] = {0, 0};
  for (auto [run, out] : {std::pair<std::function<void(nn::Precision)>, double*>{infer, infer_ms}, {train, train_ms},
                          {bev, bev_ms}}) {
    if (bf16_ok) {
      std::tie(out[0], out[1]) = paired_median_ms([&] { run(nn::Precision::kFloat32); },
                                                  [&] { run(nn::Precision::kBFloat16); });
    } else {
      out[0] = median_ms([&] { run(nn::Precision::kFloat32); }, 5, 1);
    }
  }
  for (const nn::Precision precision : {nn::Precision::kFloat32, nn::Precision::kBFloat16}) {
    if (precision == nn::Precision::kBFloat16 && !bf16_ok) break;
    model->options.precision(precision);
    print_stage_breakdown(*model, batch, nn::LossComposer(), opt, step, std::string("SECOND-IoU ") + nn::precision_name(precision));
  }
  const double peak = gemm_peak_gflops(at::kFloat);
  const double peak_bf16 = bf16_ok ? gemm_peak_gflops(at::kBFloat16) : 0;
  std::cerr << "# detector (KITTI config): " << gflop << " GFLOP per inference (BEV backbone " << bev_gflop
            << "), dense 2048^3 GEMM " << peak << " GF/s FP32, " << peak_bf16 << " GF/s BF16\n";
  report.add("second_iou_kitti_inference", infer_ms[0] / 1e3, "s", 0.7);
  report.add("second_iou_kitti_train_step", train_ms[0] / 1e3, "s", 2.2);
  report.add("second_iou_kitti_inference_gflops", gflop / (infer_ms[0] * 1e-3), "GF/s", 0);
  report.add("second_iou_kitti_inference_fraction_of_gemm", 100.0 * gflop / (infer_ms[0] * 1e-3) / peak, "%", 50);
  report.add("bev_backbone_kitti_fp32_gflops", bev_gflop / (bev_ms[0] * 1e-3), "GF/s", 0);
  report.add("bev_backbone_kitti_fp32_fraction_of_sgemm", 100.0 * bev_gflop / (bev_ms[0] * 1e-3) / peak, "%", 60);
  if (bf16_ok) {
    report.add("second_iou_kitti_inference_bf16", infer_ms[1] / 1e3, "s", 0.30);
    report.add("second_iou_kitti_inference_bf16_speedup", infer_ms[0] / infer_ms[1], "x", 2.0);
    report.add("second_iou_kitti_train_step_bf16", train_ms[1] / 1e3, "s", 1.1);
    report.add("second_iou_kitti_train_step_bf16_speedup", train_ms[0] / train_ms[1], "x", 1.8);
    report.add("bev_backbone_kitti_bf16_gflops", bev_gflop / (bev_ms[1] * 1e-3), "GF/s", 0);
    report.add("bev_backbone_kitti_bf16_fraction_of_bf16_gemm", 100.0 * bev_gflop / (bev_ms[1] * 1e-3) / peak_bf16,
               "%", 60);
  }
  for (const char* name : {"second_iou_lite", "second_iou_bench"}) bench_training_throughput(report, name, wedge, bf16_ok);
}

}  // namespace stal3d::bench
