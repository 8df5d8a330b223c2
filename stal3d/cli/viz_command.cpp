// `stal3d viz`: a BEV picture of any frame: points, ground truth (KITTI labels + calib, or
// LiDAR-frame box lines), predictions (a KITTI result file, box lines, or a checkpoint run on the
// frame) and, with --frs, STAL3D's Feature Richness Score map and its top-k mask beside the points
// (the paper's Fig. 5).

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include "stal3d/cli/commands.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/modules/adversarial/feature_richness.h"
#include "stal3d/trainers/checkpoint/checkpoint_model.h"
#include "stal3d/trainers/evaluation/predict_frame.h"
#include "stal3d/viz/bev_image.h"

namespace stal3d::cli {
namespace {

struct VizOptions {
  std::string points;
  int64_t num_features = 4;
  std::string labels, calib, boxes, pred, checkpoint;
  bool frs = false;
  double topk = 0.2;
  std::vector<double> range;  // x_min, x_max, y_min, y_max
  std::vector<double> shift;  // added to the points before the model sees them
  double pixels_per_metre = 8;
  std::string out = "output/viz.png";
};

// KITTI label or result file (camera frame) -> LiDAR boxes [M, 7]; DontCare skipped.
at::Tensor kitti_boxes(const std::string& path, const data::KittiCalib& calib) {
  std::vector<float> flat;
  for (const data::KittiObject& o : data::load_kitti_objects(path)) {
    if (o.type == "DontCare") continue;
    for (double v : data::camera_box_to_lidar(o.camera_box(), calib)) flat.push_back(static_cast<float>(v));
  }
  return at::tensor(flat, at::kFloat).reshape({-1, 7});
}

// "x y z dx dy dz heading [class [score]]" per line (the custom label format and `infer` output).
at::Tensor box_lines(const std::string& path) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), path, ": cannot open the box file");
  std::vector<float> flat;
  std::string line;
  for (int line_no = 1; std::getline(in, line); ++line_no) {
    std::istringstream fields(line);
    double v[7];
    int n = 0;
    while (n < 7 && fields >> v[n]) ++n;
    if (n == 0 && line.find_first_not_of(" \t\r") == std::string::npos) continue;
    TORCH_CHECK(n == 7, path, ":", line_no, ": expected 7 numbers (x y z dx dy dz heading) first, got ", n);
    flat.insert(flat.end(), v, v + 7);
  }
  return at::tensor(flat, at::kFloat).reshape({-1, 7});
}

void run_viz(const VizOptions& o) {
  const at::Tensor points = io::load_points_bin(o.points, o.num_features);
  viz::BevView view;
  std::unique_ptr<trainers::CheckpointModel> m;
  if (!o.checkpoint.empty()) {
    m = std::make_unique<trainers::CheckpointModel>(trainers::load_checkpoint_model(o.checkpoint));
    if (!o.shift.empty()) {
      TORCH_CHECK(o.shift.size() == 3, "--shift: expected x,y,z");
      m->target_shift_coor = {o.shift[0], o.shift[1], o.shift[2]};
    }
    const auto& r = m->config.model.point_cloud_range();
    view.x_min = r[0] - m->target_shift_coor[0], view.x_max = r[3] - m->target_shift_coor[0];
    view.y_min = r[1] - m->target_shift_coor[1], view.y_max = r[4] - m->target_shift_coor[1];
  }
  if (!o.range.empty()) {
    TORCH_CHECK(o.range.size() == 4, "--range: expected x_min,x_max,y_min,y_max");
    view.x_min = o.range[0], view.x_max = o.range[1], view.y_min = o.range[2], view.y_max = o.range[3];
  }
  view.pixels_per_metre = o.pixels_per_metre;
  TORCH_CHECK(o.frs == false || m, "--frs needs --checkpoint (the map comes from the model's class logits)");
  TORCH_CHECK((o.labels.empty() && o.pred.empty()) || !o.calib.empty(),
              "--labels / --pred are KITTI camera-frame files: give --calib too");

  viz::BevImage image(view);
  image.draw_points(points);
  int64_t num_gt = 0, num_pred = 0;
  if (!o.labels.empty()) {
    const at::Tensor gt = kitti_boxes(o.labels, data::load_kitti_calib(o.calib));
    image.draw_boxes(gt, {60, 220, 60}, 2);
    num_gt += gt.size(0);
  }
  if (!o.boxes.empty()) {
    const at::Tensor gt = box_lines(o.boxes);
    image.draw_boxes(gt, {60, 220, 60}, 2);
    num_gt += gt.size(0);
  }
  if (!o.pred.empty()) {
    const at::Tensor p = kitti_boxes(o.pred, data::load_kitti_calib(o.calib));
    image.draw_boxes(p, {240, 70, 60}, 1);
    num_pred += p.size(0);
  }
  nn::DetectorOutput out;
  if (m) {
    at::Tensor shifted = points.clone();
    for (int k = 0; k < 3; ++k) shifted.select(1, k).add_(m->target_shift_coor[k]);
    out = trainers::predict_points(m->model, m->config, shifted);
    at::Tensor boxes = out.predictions.at(0).boxes.clone();
    for (int k = 0; k < 3; ++k) boxes.select(1, k).sub_(m->target_shift_coor[k]);
    image.draw_boxes(boxes, {240, 70, 60}, 1);
    num_pred += boxes.size(0);
  }
  std::filesystem::path out_path(o.out);
  if (out_path.has_parent_path()) std::filesystem::create_directories(out_path.parent_path());
  if (!o.frs) {
    image.save_png(o.out);
  } else {
    const at::Tensor frs = nn::feature_richness(out.cls_map);           // [1, H, W]
    const at::Tensor mask = nn::topk_location_mask(frs, o.topk);        // [1, H, W]
    const auto& r = m->config.model.point_cloud_range();
    const auto& s = m->target_shift_coor;
    viz::BevImage frs_image(view), mask_image(view);
    // Shown relative to the frame's highest score: an early model's scores are all small.
    const at::Tensor shown = frs[0] / frs.max().clamp_min(1e-6);
    frs_image.draw_scalar_grid(shown, r[0] - s[0], r[3] - s[0], r[1] - s[1], r[4] - s[1]);
    mask_image.draw_scalar_grid(shown * mask[0].to(at::kFloat), r[0] - s[0], r[3] - s[0], r[1] - s[1], r[4] - s[1]);
    viz::BevImage::save_side_by_side({&image, &frs_image, &mask_image}, o.out);
    std::cout << fmt::format("FRS: mean {:.3f}, max {:.3f}; top-{:.0f}% keeps {} of {} BEV locations\n",
                             frs.mean().item<double>(), frs.max().item<double>(), 100 * o.topk,
                             mask.sum().item<int64_t>(), mask.numel());
  }
  std::cout << fmt::format("wrote {} ({} points, {} ground-truth boxes, {} predictions{})\n", o.out, points.size(0),
                           num_gt, num_pred, o.frs ? "; panels: points | FRS | top-k FRS" : "");
}

}  // namespace

void register_viz(CLI::App& app, Action* action) {
  auto o = std::make_shared<VizOptions>();
  CLI::App* sub = app.add_subcommand("viz", "BEV PNG of a frame: points, ground truth, predictions, FRS map");
  sub->add_option("--points", o->points, "point file (.bin, float32)")->required();
  sub->add_option("--features", o->num_features, "float32 columns per point")->capture_default_str();
  sub->add_option("--labels", o->labels, "KITTI label file (camera frame; needs --calib), drawn green");
  sub->add_option("--calib", o->calib, "KITTI calib file");
  sub->add_option("--boxes", o->boxes, "LiDAR-frame box lines 'x y z dx dy dz heading ...', drawn green");
  sub->add_option("--pred", o->pred, "KITTI result file (needs --calib), drawn red");
  sub->add_option("--checkpoint", o->checkpoint, "run this checkpoint on the frame, predictions drawn red");
  sub->add_flag("--frs", o->frs, "add the Feature Richness Score map and its top-k mask (needs --checkpoint)");
  sub->add_option("--topk", o->topk, "fraction of BEV locations the FRS mask keeps")->capture_default_str();
  sub->add_option("--range", o->range, "x_min,x_max,y_min,y_max in metres")->delimiter(',');
  sub->add_option("--shift", o->shift, "x,y,z added to the points for the model (default: the checkpoint's target shift)")
      ->delimiter(',');
  sub->add_option("--ppm", o->pixels_per_metre, "pixels per metre")->capture_default_str();
  sub->add_option("--out", o->out, "PNG path")->capture_default_str();
  sub->callback([o, action] { *action = [o] { run_viz(*o); }; });
}

}  // namespace stal3d::cli
