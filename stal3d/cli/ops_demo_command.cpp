// `stal3d ops-demo`: the geometry ops on a real KITTI frame. Voxelizes it with the OpenPCDet KITTI
// settings, counts LiDAR points in the labelled boxes, simulates a detector's duplicate
// detections around each labelled box and lets rotated NMS collapse them, then writes a BEV
// picture and a JSON summary.

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>

#include "stal3d/cli/commands.h"
#include "stal3d/common/atomic_file.h"
#include "stal3d/common/runtime.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/ops/ops.h"
#include "stal3d/viz/bev_image.h"

namespace stal3d::cli {
namespace {

struct OpsDemoOptions {
  std::string data_root;  // KITTI object root (holds training/)
  std::string frame = "000000";
  std::string out_dir = "output/ops_demo";
  int duplicates = 20;
  double nms_threshold = 0.1;
  unsigned seed = 0;
};

template <typename F>
double median_ms(F&& f, int runs = 7) {
  std::vector<double> t;
  for (int r = 0; r < runs; ++r) {
    const auto start = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

void run_ops_demo(const OpsDemoOptions& o) {
  namespace fs = std::filesystem;
  const fs::path training = fs::path(o.data_root) / "training";
  const at::Tensor points =
      io::load_points_bin((training / "velodyne" / (o.frame + ".bin")).string(), 4);
  const data::KittiCalib calib = data::load_kitti_calib((training / "calib" / (o.frame + ".txt")).string());
  const auto objects = data::load_kitti_objects((training / "label_2" / (o.frame + ".txt")).string());

  std::vector<std::string> names;
  std::vector<double> flat;
  for (const auto& obj : objects) {
    if (obj.type == "DontCare") continue;
    const auto box = data::camera_box_to_lidar(obj.camera_box(), calib);
    flat.insert(flat.end(), box.begin(), box.end());
    names.push_back(obj.type);
  }
  const int64_t num_gt = static_cast<int64_t>(names.size());
  const at::Tensor gt = at::tensor(flat, at::kDouble).reshape({num_gt, 7}).to(at::kFloat);

  std::cout << fmt::format("frame {} : {} points, {} labelled objects ({})\n", o.frame,
                           points.size(0), num_gt, describe_runtime());

  // Voxelization, OpenPCDet KITTI SECOND settings (test-time voxel cap).
  const std::vector<double> voxel_size{0.05, 0.05, 0.1};
  const std::vector<double> range{0, -40, -3, 70.4, 40, 1};
  at::Tensor voxels, coords, num_points;
  const double vox_ms = median_ms([&] {
    std::tie(voxels, coords, num_points) = ops::voxelize(points, voxel_size, range, 5, 40000);
  });
  const at::Tensor features = ops::mean_vfe(voxels, num_points);
  const int64_t kept_points = num_points.sum().item<int64_t>();
  std::cout << fmt::format("voxelize  : {} voxels holding {} points, features {}x{}, {:.2f} ms\n",
                           voxels.size(0), kept_points, features.size(0), features.size(1), vox_ms);

  // Points inside each labelled box.
  const at::Tensor owner = ops::points_in_boxes_index(points.narrow(1, 0, 3).contiguous(), gt);
  const at::Tensor counts = at::bincount(owner.add(1), {}, num_gt + 1).narrow(0, 1, num_gt);
  nlohmann::json objects_json = nlohmann::json::array();
  for (int64_t i = 0; i < num_gt; ++i) {
    const auto b = gt[i];
    const double dist = std::hypot(b[0].item<double>(), b[1].item<double>());
    std::cout << fmt::format("  {:<10s} at {:5.1f} m : {:5d} points inside\n", names[i], dist,
                             counts[i].item<int64_t>());
    objects_json.push_back({{"class", names[i]},
                            {"range_m", dist},
                            {"points_inside", counts[i].item<int64_t>()}});
  }

  // A detector's duplicates: jittered copies of every box with random scores, then NMS.
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> jitter(0.0, 0.15), turn(0.0, 0.05);
  std::uniform_real_distribution<double> score(0.1, 1.0);
  std::vector<double> dets, scores;
  for (int64_t i = 0; i < num_gt; ++i) {
    const auto b = gt[i].to(at::kDouble);
    for (int k = 0; k < o.duplicates; ++k) {
      dets.insert(dets.end(), {b[0].item<double>() + jitter(rng), b[1].item<double>() + jitter(rng),
                               b[2].item<double>() + jitter(rng), b[3].item<double>() * (1 + 0.3 * jitter(rng)),
                               b[4].item<double>() * (1 + 0.3 * jitter(rng)), b[5].item<double>(),
                               b[6].item<double>() + turn(rng)});
      scores.push_back(score(rng));
    }
  }
  const int64_t num_dets = static_cast<int64_t>(scores.size());
  const at::Tensor det_boxes = at::tensor(dets, at::kDouble).reshape({num_dets, 7}).to(at::kFloat);
  const at::Tensor det_scores = at::tensor(scores, at::kDouble).to(at::kFloat);
  at::Tensor keep;
  const double nms_ms = median_ms([&] { keep = ops::nms_rotated(det_boxes, det_scores, o.nms_threshold); });
  const at::Tensor kept = det_boxes.index_select(0, keep);
  const at::Tensor iou3d = num_gt > 0 && keep.numel() > 0 ? ops::boxes_iou_3d(kept, gt) : at::zeros({0, 0});
  const double best_mean = iou3d.numel() > 0 ? std::get<0>(iou3d.max(1)).mean().item<double>() : 0.0;
  std::cout << fmt::format(
      "nms       : {} duplicates of {} boxes -> {} kept at BEV IoU > {} ({:.3f} ms); mean 3-D IoU of the "
      "kept boxes to their object {:.3f}\n",
      num_dets, num_gt, keep.numel(), o.nms_threshold, nms_ms, best_mean);

  // Picture and summary.
  viz::BevImage image(viz::BevView{0, 70.4, -40, 40, 10});
  image.draw_points(points);
  image.draw_boxes(det_boxes, {90, 90, 160});
  image.draw_boxes(gt, {60, 220, 60}, 3);
  image.draw_boxes(kept, {240, 60, 60}, 1);
  const fs::path out(o.out_dir);
  const std::string png = (out / ("bev_" + o.frame + ".png")).string();
  image.save_png(png);
  const nlohmann::json summary = {
      {"frame", o.frame},
      {"points", points.size(0)},
      {"voxelize", {{"voxels", voxels.size(0)}, {"points_kept", kept_points}, {"median_ms", vox_ms}}},
      {"objects", objects_json},
      {"nms",
       {{"detections", num_dets},
        {"kept", keep.numel()},
        {"threshold", o.nms_threshold},
        {"median_ms", nms_ms},
        {"mean_best_iou_3d", best_mean}}},
      {"png", png}};
  write_file_atomic((out / ("ops_demo_" + o.frame + ".json")).string(), summary.dump(2) + "\n");
  std::cout << "wrote " << png << " and " << (out / ("ops_demo_" + o.frame + ".json")).string()
            << "\n";
}

}  // namespace

void register_ops_demo(CLI::App& app, Action* action) {
  auto options = std::make_shared<OpsDemoOptions>();
  CLI::App* sub = app.add_subcommand("ops-demo", "run the geometry ops on a real KITTI frame");
  sub->add_option("--data", options->data_root, "KITTI object root (holds training/)")->required();
  sub->add_option("--frame", options->frame, "frame id")->capture_default_str();
  sub->add_option("--out", options->out_dir, "output folder")->capture_default_str();
  sub->add_option("--duplicates", options->duplicates, "simulated detections per object")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--seed", options->seed, "random seed")->capture_default_str();
  sub->callback([options, action] { *action = [options] { run_ops_demo(*options); }; });
}

}  // namespace stal3d::cli
