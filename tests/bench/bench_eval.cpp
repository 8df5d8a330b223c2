// The `eval` benchmark group: a KITTI-val-sized evaluation (3769 frames, ~15k ground truths,
// ~100k detections) generated as label_2 / result folders in a temp dir, timed from reading the
// files to the finished AP table, as `stal3d eval` runs it.

#include <Eigen/Core>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <unistd.h>
#include <vector>

#include "bench_groups.h"
#include "bench_util.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/eval/eval_io.h"
#include "stal3d/eval/eval_table.h"
#include "stal3d/eval/kitti_eval.h"
#include "stal3d/eval/prediction_export.h"

namespace stal3d::bench {

void bench_eval(Report& report) {
  namespace fs = std::filesystem;
  const fs::path root =
      fs::temp_directory_path() / ("stal3d_bench_eval_" + std::to_string(::getpid()));
  fs::create_directories(root / "label_2");
  fs::create_directories(root / "pred");
  // A KITTI-like camera: P2 of the object benchmark, identity rectification.
  data::KittiCalib calib;
  calib.P2 << 721.5377, 0, 609.5593, 44.85728, 0, 721.5377, 172.854, 0.2163791, 0, 0, 1,
      0.002745884;
  const data::ImageSize image{1242, 375};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  const char* gt_classes[] = {"Car", "Car",        "Car",     "Car", "Car",  "Car",
                              "Car", "Pedestrian", "Cyclist", "Van", "Truck"};
  struct Size {
    double l, h, w;
  };
  auto size_of = [](const std::string& c) -> Size {
    if (c == "Pedestrian") return {0.8, 1.75, 0.65};
    if (c == "Cyclist") return {1.75, 1.75, 0.6};
    if (c == "Van") return {5.1, 2.2, 1.9};
    if (c == "Truck") return {10.0, 3.2, 2.6};
    return {3.9, 1.55, 1.6};
  };
  auto make = [&](const std::string& type, double x, double z, double ry, Size s) {
    data::KittiObject o;
    o.type = type;
    o.x = x;
    o.y = 1.65 + 0.1 * noise(rng);
    o.z = z;
    o.l = s.l;
    o.h = s.h;
    o.w = s.w;
    o.ry = ry;
    o.alpha = ry - std::atan2(x, z);
    o.bbox = data::project_camera_box(o.camera_box(), calib, image);
    return o;
  };
  const int num_frames = 3769;
  std::vector<std::string> ids;
  int64_t num_gt = 0, num_det = 0;
  for (int f = 0; f < num_frames; ++f) {
    char id[16];
    std::snprintf(id, sizeof(id), "%06d", f);
    ids.push_back(id);
    std::string gt_text, det_text;
    std::vector<data::KittiObject> dets;
    const int n = 1 + static_cast<int>(uni(rng) * 7);  // 1..7, mean 4 (+ DontCare)
    for (int k = 0; k < n; ++k) {
      const std::string cls = gt_classes[static_cast<int>(uni(rng) * 11) % 11];
      const double z = 5 + 60 * uni(rng);
      const double x = (uni(rng) - 0.5) * z;
      auto g = make(cls, x, z, (uni(rng) - 0.5) * 6.28, size_of(cls));
      g.truncated = uni(rng) < 0.8 ? 0.0 : 0.3 * uni(rng);
      g.occluded = static_cast<int>(uni(rng) * 3);
      char line[512];
      std::snprintf(line, sizeof(line),
                    "%s %.2f %d %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f\n",
                    g.type.c_str(), g.truncated, g.occluded, g.alpha, g.bbox[0], g.bbox[1],
                    g.bbox[2], g.bbox[3], g.h, g.w, g.l, g.x, g.y, g.z, g.ry);
      gt_text += line;
      ++num_gt;
      // Several overlapping detections per object (a detector before a tight NMS), noisy boxes.
      for (int c = 0; c < 4; ++c) {
        if (uni(rng) < 0.15) continue;
        const std::string dc = cls == "Van" || cls == "Truck" ? "Car" : cls;
        const double jitter = 0.1 + 0.3 * c;
        auto d = make(dc, g.x + jitter * noise(rng), g.z + jitter * noise(rng),
                      g.ry + 0.1 * noise(rng), size_of(dc));
        d.score = std::max(0.01, std::min(0.99, 0.9 - 0.2 * c + 0.1 * noise(rng)));
        dets.push_back(d);
      }
    }
    gt_text += "DontCare -1 -1 -10 500.00 170.00 560.00 190.00 -1 -1 -1 -1000 -1000 -1000 -10\n";
    // False positives spread over the view.
    const int fps = 10 + static_cast<int>(uni(rng) * 15);
    for (int k = 0; k < fps; ++k) {
      const std::string cls = k % 3 == 0 ? "Car" : k % 3 == 1 ? "Pedestrian" : "Cyclist";
      const double z = 5 + 60 * uni(rng);
      auto d = make(cls, (uni(rng) - 0.5) * z, z, (uni(rng) - 0.5) * 6.28, size_of(cls));
      d.score = 0.3 * uni(rng);
      dets.push_back(d);
    }
    for (auto& d : dets) {
      d.has_score = true;
      d.truncated = -1;
      d.occluded = -1;
      det_text += eval::format_kitti_result_line(d) + "\n";
    }
    num_det += static_cast<int64_t>(dets.size());
    std::ofstream(root / "label_2" / (std::string(id) + ".txt")) << gt_text;
    std::ofstream(root / "pred" / (std::string(id) + ".txt")) << det_text;
  }
  std::cerr << "# eval: " << num_frames << " frames, " << num_gt << " ground truths (+"
            << num_frames << " DontCare), " << num_det << " detections\n";

  const auto start = std::chrono::steady_clock::now();
  const auto gt = eval::load_ground_truth((root / "label_2").string(), ids);
  const auto pred = eval::load_predictions((root / "pred").string());
  const auto loaded = std::chrono::steady_clock::now();
  const auto result = eval::evaluate_kitti(gt, pred);
  const std::string table = eval::format_eval_table(result);
  const auto done = std::chrono::steady_clock::now();
  const double load_s = std::chrono::duration<double>(loaded - start).count();
  const double total_s = std::chrono::duration<double>(done - start).count();
  std::cerr << "# eval: read " << load_s << " s, evaluate " << total_s - load_s
            << " s; Car 3d moderate R40 " << result.get("Car").ap_r40[eval::kMetric3d][1] << "\n";
  fs::remove_all(root);
  report.add("eval_kitti_val_3769_frames", total_s, "s", 30);
}

}  // namespace stal3d::bench
