// The `memory` benchmark group: resident memory of a long inference loop. The lite SECOND-IoU runs
// 500 times over the real KITTI frames (cycled, each voxelized afresh as `stal3d infer` does); the
// figure compares the resident set at the end of a 50-frame warm-up (allocator pools and LibTorch's
// caches filled) with the one at the end (target: at most 5 % growth).

#include <ATen/ATen.h>
#include <torch/utils.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "bench_groups.h"
#include "bench_util.h"
#include "stal3d/common/resident_memory.h"
#include "stal3d/config/model_config.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/modules/detectors/detector_factory.h"
#include "stal3d/trainers/evaluation/predict_frame.h"

namespace stal3d::bench {
void bench_memory(Report& report, const std::string& frame) {
  namespace fs = std::filesystem;
  const fs::path velodyne = fs::path(frame).parent_path();
  std::vector<at::Tensor> clouds;
  for (const auto& e : fs::directory_iterator(velodyne))
    if (e.path().extension() == ".bin") clouds.push_back(io::load_points_bin(e.path().string(), 4));
  const auto cfg = config::load_model_config(std::string(STAL3D_SOURCE_DIR) + "/configs/models/second_iou_lite.json");
  nn::Detector model = nn::make_detector(cfg.detector, cfg.model, cfg.pv_rcnn);
  model->eval();
  torch::NoGradGuard no_grad;
  const int warmup = 50, frames = 500;
  double after_warmup = 0;
  for (int i = 0; i < frames; ++i) {
    trainers::predict_points(model, cfg, clouds[static_cast<size_t>(i) % clouds.size()]);
    if (i + 1 == warmup) after_warmup = resident_memory_mb();
  }
  const double end = resident_memory_mb();
  std::cerr << "# memory: lite inference, " << frames << " frames over " << clouds.size() << " real frames: resident "
            << after_warmup << " MB after " << warmup << ", " << end << " MB at the end\n";
  // Bench units read "%" as higher-is-better: the figure is warm-up size / final size, so growth of
  // at most 5 % is a figure of at least 100 / 1.05 = 95.2 %.
  report.add("inference_500_frames_resident_warmup_over_end", 100.0 * after_warmup / end, "%", 100.0 / 1.05);
}

}  // namespace stal3d::bench
