// PV-RCNN with OpenPCDet's KITTI config (configs/models/pv_rcnn_kitti.json) on the real KITTI
// frame's wedge, as the SECOND-IoU figures of bench_detector.cpp: inference and one training step
// (Adam one-cycle), medians, with the per-stage breakdown of a few more runs. FP32 only: the
// point stages have no BF16 path.

#include <ATen/ATen.h>
#include <torch/utils.h>

#include <chrono>
#include <iostream>
#include <memory>

#include "bench_groups.h"
#include "bench_util.h"
#include "kitti_frame_batch.h"
#include "stal3d/modules/detectors/pv_rcnn.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "stal3d/trainers/optim/one_cycle.h"

namespace stal3d::bench {

void bench_pv_rcnn(Report& report, const std::string& frame) {
  const auto cfg = config::load_model_config(std::string(STAL3D_SOURCE_DIR) + "/configs/models/pv_rcnn_kitti.json");
  const nn::Batch batch = kitti_frame_batch(frame, cfg);
  nn::PVRCNN model(nn::PVRCNNOptions(cfg.model, cfg.pv_rcnn));
  const nn::LossComposer losses(cfg.loss_weights);
  trainers::OneCycleOptions oc;
  oc.total_steps = 1000;
  trainers::AdamOneCycle opt(model->parameters(), oc);
  int64_t step = 0;
  auto infer = [&] {
    model->eval();
    torch::NoGradGuard no_grad;
    model->forward(batch);
  };
  auto train = [&] {
    model->train();
    opt.zero_grad();
    losses.total(model->forward(batch).losses).backward();
    opt.step(step++);
  };
  const double infer_ms = median_ms(infer, 5, 1);
  const double train_ms = median_ms(train, 5, 1);

  auto times = std::make_shared<nn::StageTimes>();
  model->stage_times = times;
  const int runs = 3;
  model->eval();
  for (int r = 0; r < runs; ++r) {
    torch::NoGradGuard no_grad;
    model->forward(batch);
  }
  std::cerr << "# pv_rcnn inference: " << nn::StageTimes::format(times->forward, runs) << "\n";
  times->clear();
  model->train();
  double optimizer_s = 0;
  for (int r = 0; r < runs; ++r) {
    opt.zero_grad();
    const at::Tensor loss = losses.total(model->forward(batch).losses);
    times->begin_backward();
    loss.backward();
    times->end_backward("backbone_3d_and_compression");
    const auto t0 = std::chrono::steady_clock::now();
    opt.step(step++);
    optimizer_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  times->add(times->backward, "optimizer_step", optimizer_s);
  std::cerr << "# pv_rcnn train step, forward: " << nn::StageTimes::format(times->forward, runs) << "\n";
  std::cerr << "# pv_rcnn train step, backward + optimizer: " << nn::StageTimes::format(times->backward, runs) << "\n";
  std::cerr << "# pv_rcnn: " << batch.points[0].size(0) << " points, " << batch.voxels.size(0) << " voxels, "
            << cfg.pv_rcnn.num_keypoints << " keypoints, " << batch.gt_boxes.size(1) << " labelled objects\n";
  report.add("pv_rcnn_kitti_inference", infer_ms / 1e3, "s", 1.5);
  report.add("pv_rcnn_kitti_train_step", train_ms / 1e3, "s", 4.0);
}

}  // namespace stal3d::bench
