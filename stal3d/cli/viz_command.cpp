// `stal3d viz`: a BEV picture of any frame: points, ground truth (KITTI labels + calib, or
// LiDAR-frame box lines), predictions (a KITTI result file, box lines, or a checkpoint run on the
// frame) and, with --frs, STAL3D's Feature Richness Score map and its top-k mask beside the points
// (the paper's Fig. 5). With --html, the same frame as a self-contained 3-D page (three.js).

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include "stal3d/cli/commands.h"
#include "stal3d/cli/precision_option.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/modules/adversarial/feature_richness.h"
#include "stal3d/trainers/checkpoint/checkpoint_model.h"
#include "stal3d/trainers/evaluation/predict_frame.h"
#include "stal3d/viz/bev_image.h"
#include "stal3d/viz/html_scene.h"

namespace stal3d::cli {
namespace {

struct VizOptions {
  std::string points;
  int64_t num_features = 4;
  std::string labels, calib, boxes, pred, checkpoint;
  std::string precision;
  bool frs = false;
  double topk = 0.2;
  std::vector<double> range;  // x_min, x_max, y_min, y_max
  std::vector<double> shift;  // added to the points before the model sees them
  // The LiDAR in the files' frame (Argoverse 2's sweeps are in the ego frame): subtracted from the
  // points and the --boxes, so every frame is drawn round its sensor, heights as a sensor sees them.
  std::vector<double> sensor_origin;
  double pixels_per_metre = 8;
  std::string out = "output/viz.png";
  bool out_given = false;
  std::string html;  // the 3-D page; then the PNG only when --out is given too
};

constexpr viz::Rgb kGtColour = {60, 220, 60}, kPredColour = {240, 70, 60};

// Boxes of one kind (ground truth or predictions) from every source, for the HTML layers.
struct BoxList {
  std::vector<float> flat;
  std::vector<std::string> classes;
  std::vector<double> scores;
  bool any_score = false;

  void add(const at::Tensor& boxes, const std::vector<std::string>& names, const std::vector<double>& box_scores) {
    const at::Tensor b = boxes.to(at::kFloat).contiguous();
    for (int64_t i = 0; i < b.size(0); ++i) {
      for (int k = 0; k < 7; ++k) flat.push_back(b[i][k].item<float>());
      classes.push_back(i < static_cast<int64_t>(names.size()) ? names[i] : "");
      scores.push_back(i < static_cast<int64_t>(box_scores.size()) ? box_scores[i] : 1.0);
    }
    any_score = any_score || !box_scores.empty();
  }
  viz::HtmlBoxLayer layer(const std::string& name, viz::Rgb colour) const {
    viz::HtmlBoxLayer l;
    l.name = name;
    l.boxes = at::tensor(flat, at::kFloat).reshape({-1, 7});
    l.classes = classes;
    if (any_score) l.scores = scores;
    l.colour = colour;
    return l;
  }
};

// The class names and scores of a KITTI label or result file, in kitti_boxes' order.
void kitti_names(const std::string& path, std::vector<std::string>* names, std::vector<double>* scores) {
  for (const data::KittiObject& o : data::load_kitti_objects(path)) {
    if (o.type == "DontCare") continue;
    names->push_back(o.type);
    if (o.has_score) scores->push_back(o.score);
  }
}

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

// Moves x, y, z of each row by -origin (points or boxes); no origin given: unchanged.
at::Tensor from_sensor_origin(at::Tensor rows, const std::vector<double>& origin) {
  if (origin.empty()) return rows;
  TORCH_CHECK(origin.size() == 3, "--sensor-origin: expected x,y,z, got ", origin.size(), " values");
  rows = rows.clone();
  for (int k = 0; k < 3; ++k) rows.select(1, k).sub_(origin[k]);
  return rows;
}

void run_viz(const VizOptions& o) {
  const at::Tensor points = from_sensor_origin(io::load_points_bin(o.points, o.num_features), o.sensor_origin);
  viz::BevView view;
  std::unique_ptr<trainers::CheckpointModel> m;
  if (!o.checkpoint.empty()) {
    m = std::make_unique<trainers::CheckpointModel>(
        trainers::load_checkpoint_model(o.checkpoint, precision_from_option(o.precision)));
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
  TORCH_CHECK(o.sensor_origin.empty() || (o.labels.empty() && o.pred.empty() && !m),
              "--sensor-origin moves the points and --boxes of another frame; KITTI --labels / --pred and a "
              "--checkpoint's boxes are in the KITTI LiDAR frame already");
  TORCH_CHECK((o.labels.empty() && o.pred.empty()) || !o.calib.empty(),
              "--labels / --pred are KITTI camera-frame files: give --calib too");

  viz::BevImage image(view);
  image.draw_points(points);
  int64_t num_gt = 0, num_pred = 0;
  BoxList gt_list, pred_list;
  if (!o.labels.empty()) {
    const at::Tensor gt = kitti_boxes(o.labels, data::load_kitti_calib(o.calib));
    image.draw_boxes(gt, kGtColour, 2);
    num_gt += gt.size(0);
    std::vector<std::string> names;
    std::vector<double> unused;
    kitti_names(o.labels, &names, &unused);
    gt_list.add(gt, names, {});
  }
  if (!o.boxes.empty()) {
    const at::Tensor gt = from_sensor_origin(box_lines(o.boxes), o.sensor_origin);
    image.draw_boxes(gt, kGtColour, 2);
    num_gt += gt.size(0);
    gt_list.add(gt, {}, {});
  }
  if (!o.pred.empty()) {
    const at::Tensor p = kitti_boxes(o.pred, data::load_kitti_calib(o.calib));
    image.draw_boxes(p, kPredColour, 1);
    num_pred += p.size(0);
    std::vector<std::string> names;
    std::vector<double> scores;
    kitti_names(o.pred, &names, &scores);
    pred_list.add(p, names, scores);
  }
  nn::DetectorOutput out;
  if (m) {
    at::Tensor shifted = points.clone();
    for (int k = 0; k < 3; ++k) shifted.select(1, k).add_(m->target_shift_coor[k]);
    out = trainers::predict_points(m->model, m->config, shifted);
    at::Tensor boxes = out.predictions.at(0).boxes.clone();
    for (int k = 0; k < 3; ++k) boxes.select(1, k).sub_(m->target_shift_coor[k]);
    image.draw_boxes(boxes, kPredColour, 1);
    num_pred += boxes.size(0);
    std::vector<std::string> names;
    std::vector<double> scores;
    const nn::FramePredictions& fp = out.predictions.at(0);
    for (int64_t i = 0; i < boxes.size(0); ++i) {
      names.push_back(m->config.model.classes().at(fp.labels[i].item<int64_t>() - 1).name);
      scores.push_back(fp.scores[i].item<double>());
    }
    pred_list.add(boxes, names, scores);
  }
  if (!o.html.empty()) {
    viz::HtmlScene scene;
    scene.title = std::filesystem::path(o.points).filename().string();
    scene.points = points;
    if (!gt_list.classes.empty()) scene.layers.push_back(gt_list.layer("ground truth", kGtColour));
    if (!pred_list.classes.empty() || m) scene.layers.push_back(pred_list.layer("predictions", kPredColour));
    if (o.frs) {
      const at::Tensor frs = nn::feature_richness(out.cls_map)[0];
      const auto& r = m->config.model.point_cloud_range();
      const auto& sh = m->target_shift_coor;
      viz::HtmlOverlay overlay;
      overlay.values = frs / frs.max().clamp_min(1e-6);
      overlay.x_min = r[0] - sh[0], overlay.x_max = r[3] - sh[0], overlay.y_min = r[1] - sh[1], overlay.y_max = r[4] - sh[1];
      overlay.z = r[2] - sh[2] + 0.05;
      scene.overlay = overlay;
    }
    viz::write_html_scene(scene, o.html);
    std::cout << fmt::format("wrote {} ({} points, {} ground-truth boxes, {} predictions, 3-D view)\n", o.html,
                             points.size(0), num_gt, num_pred);
    if (!o.out_given) return;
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
  sub->add_option("--sensor-origin", o->sensor_origin,
                  "the LiDAR's x,y,z in the files' frame (subtracted from the points and --boxes)")
      ->delimiter(',');
  sub->add_option("--pred", o->pred, "KITTI result file (needs --calib), drawn red");
  sub->add_option("--checkpoint", o->checkpoint, "run this checkpoint on the frame, predictions drawn red");
  add_precision_option(sub, &o->precision);
  sub->add_flag("--frs", o->frs, "add the Feature Richness Score map and its top-k mask (needs --checkpoint)");
  sub->add_option("--topk", o->topk, "fraction of BEV locations the FRS mask keeps")->capture_default_str();
  sub->add_option("--range", o->range, "x_min,x_max,y_min,y_max in metres")->delimiter(',');
  sub->add_option("--shift", o->shift, "x,y,z added to the points for the model (default: the checkpoint's target shift)")
      ->delimiter(',');
  sub->add_option("--ppm", o->pixels_per_metre, "pixels per metre")->capture_default_str();
  CLI::Option* out = sub->add_option("--out", o->out, "PNG path")->capture_default_str();
  sub->add_option("--html", o->html,
                  "also (or, without --out, only) write the frame as a self-contained 3-D HTML page");
  sub->callback([o, out, action] {
    o->out_given = out->count() > 0;
    *action = [o] { run_viz(*o); };
  });
}

}  // namespace stal3d::cli
