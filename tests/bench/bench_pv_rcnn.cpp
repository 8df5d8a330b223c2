// PV-RCNN with OpenPCDet's KITTI config (configs/models/pv_rcnn_kitti.json) on the real KITTI
// frame's wedge, as the SECOND-IoU figures of bench_detector.cpp: inference and one training step
// (Adam one-cycle), medians, with the per-stage breakdown of a few more runs. FP32 only: the
// point stages have no BF16 path.

#include <ATen/ATen.h>
#include <torch/utils.h>

#include <iostream>

#include "bench_groups.h"
#include <torch/csrc/autograd/profiler_legacy.h>
#include <cstdlib>
#include "bench_util.h"
#include "kitti_frame_batch.h"
#include "stage_breakdown.h"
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
  if (std::getenv("PV_PROFILE")) {
    train();
    {
      torch::autograd::profiler::RecordProfile guard("/tmp/pv_profile.json");
      train();
    }
    return;
  }
  const double infer_ms = median_ms(infer, 5, 1);
  const double train_ms = median_ms(train, 5, 1);

  print_stage_breakdown(*model, batch, losses, opt, step, "PV-RCNN FP32");
  std::cerr << "# pv_rcnn: " << batch.points[0].size(0) << " points, " << batch.voxels.size(0) << " voxels, "
            << cfg.pv_rcnn.num_keypoints << " keypoints, " << batch.gt_boxes.size(1) << " labelled objects\n";
  report.add("pv_rcnn_kitti_inference", infer_ms / 1e3, "s", 1.5);
  report.add("pv_rcnn_kitti_train_step", train_ms / 1e3, "s", 4.0);
}

}  // namespace stal3d::bench
