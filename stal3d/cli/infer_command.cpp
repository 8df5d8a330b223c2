// `stal3d infer`: a trained checkpoint on a folder of point clouds. With KITTI calibration files
// the output is one KITTI result file per frame (camera frame, 16 fields); without, one LiDAR-frame
// line per box: x y z dx dy dz heading class score. --html DIR adds one 3-D page per frame.

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/cli/precision_option.h"
#include "stal3d/common/atomic_file.h"
#include "stal3d/common/progress_bar.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/eval/prediction_export.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/trainers/checkpoint/checkpoint_model.h"
#include "stal3d/trainers/evaluation/predict_frame.h"
#include "stal3d/viz/html_scene.h"

namespace stal3d::cli {
namespace fs = std::filesystem;
namespace {

struct InferOptions {
  std::string checkpoint;
  std::string points;
  std::string calib_dir;
  std::string out_dir;
  int64_t num_features = 4;
  std::vector<double> shift;  // default: the checkpoint's target shift_coor
  std::string html_dir;       // one <frame>.html per point file
  std::string precision;
};

void run_infer(const InferOptions& o) {
  trainers::CheckpointModel m = trainers::load_checkpoint_model(o.checkpoint, precision_from_option(o.precision));
  std::array<double, 3> shift = m.target_shift_coor;
  if (!o.shift.empty()) {
    TORCH_CHECK(o.shift.size() == 3, "--shift: expected x,y,z, got ", o.shift.size(), " values");
    shift = {o.shift[0], o.shift[1], o.shift[2]};
  }
  std::vector<fs::path> files;
  if (fs::is_directory(o.points)) {
    for (const auto& e : fs::directory_iterator(o.points))
      if (e.path().extension() == ".bin") files.push_back(e.path());
  } else {
    TORCH_CHECK(fs::exists(o.points), "--points: ", o.points, " does not exist");
    files.push_back(o.points);
  }
  std::sort(files.begin(), files.end());
  TORCH_CHECK(!files.empty(), "--points: no .bin files in ", o.points);
  fs::create_directories(o.out_dir);
  std::vector<std::string> names;
  for (const auto& c : m.config.model.classes()) names.push_back(c.name);

  ProgressBar bar(static_cast<int64_t>(files.size()), "infer", std::cout);
  int64_t boxes_written = 0, done = 0;
  for (const fs::path& f : files) {
    at::Tensor points = io::load_points_bin(f.string(), o.num_features).clone();
    for (int k = 0; k < 3; ++k) points.select(1, k).add_(shift[k]);
    const nn::DetectorOutput out = trainers::predict_points(m.model, m.config, points);
    const nn::FramePredictions& p = out.predictions.at(0);
    const at::Tensor boxes = p.boxes.to(at::kDouble).contiguous();
    const std::string id = f.stem().string();
    std::vector<eval::LidarPrediction> preds;
    for (int64_t i = 0; i < boxes.size(0); ++i) {
      eval::LidarPrediction lp;
      for (int k = 0; k < 7; ++k) lp.box[k] = boxes[i][k].item<double>();
      lp.score = p.scores[i].item<double>();
      lp.name = names.at(p.labels[i].item<int64_t>() - 1);
      preds.push_back(lp);
    }
    const std::string out_path = o.out_dir + "/" + id + ".txt";
    if (!o.calib_dir.empty()) {
      const data::KittiCalib calib = data::load_kitti_calib(o.calib_dir + "/" + id + ".txt");
      eval::ExportOptions eo;
      eo.shift_coor = shift;
      eval::write_kitti_result_file(out_path, eval::predictions_to_kitti(preds, calib, data::ImageSize{}, eo));
    } else {
      std::string text;
      for (const auto& lp : preds) {
        text += fmt::format("{:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {:.4f} {} {:.4f}\n", lp.box[0] - shift[0],
                            lp.box[1] - shift[1], lp.box[2] - shift[2], lp.box[3], lp.box[4], lp.box[5], lp.box[6],
                            lp.name, lp.score);
      }
      write_file_atomic(out_path, text);
    }
    if (!o.html_dir.empty()) {
      viz::HtmlScene scene;
      scene.title = f.filename().string();
      scene.points = io::load_points_bin(f.string(), o.num_features);
      viz::HtmlBoxLayer layer;
      layer.name = "predictions";
      at::Tensor unshifted = p.boxes.to(at::kFloat).clone();
      for (int k = 0; k < 3; ++k) unshifted.select(1, k).sub_(static_cast<float>(shift[k]));
      layer.boxes = unshifted;
      for (const auto& lp : preds) {
        layer.classes.push_back(lp.name);
        layer.scores.push_back(lp.score);
      }
      scene.layers.push_back(layer);
      viz::write_html_scene(scene, o.html_dir + "/" + id + ".html");
    }
    boxes_written += static_cast<int64_t>(preds.size());
    bar.update(++done);
  }
  bar.finish();
  std::cout << fmt::format("wrote {} boxes for {} frames to {} ({})\n", boxes_written, files.size(), o.out_dir,
                           o.calib_dir.empty() ? "LiDAR-frame lines" : "KITTI result files");
  if (!o.html_dir.empty()) std::cout << fmt::format("wrote {} 3-D pages to {}\n", files.size(), o.html_dir);
}

}  // namespace

void register_infer(CLI::App& app, Action* action) {
  auto o = std::make_shared<InferOptions>();
  CLI::App* sub = app.add_subcommand("infer", "run a trained checkpoint on point clouds, write detections");
  sub->add_option("--checkpoint", o->checkpoint, "checkpoint written by stal3d train (ckpt/*.pt)")->required();
  sub->add_option("--points", o->points, "a .bin point file or a folder of them (float32 x, y, z, ...)")->required();
  sub->add_option("--out", o->out_dir, "output folder: one <frame>.txt per point file")->required();
  sub->add_option("--calib", o->calib_dir, "KITTI calib folder: write KITTI result files (camera frame)");
  sub->add_option("--features", o->num_features, "float32 columns per point in the .bin files")->capture_default_str();
  sub->add_option("--shift", o->shift, "x y z added to the points (default: the checkpoint's target shift_coor)")
      ->expected(3)
      ->delimiter(',');
  add_precision_option(sub, &o->precision);
  sub->add_option("--html", o->html_dir, "also write one self-contained 3-D HTML page per frame into this folder");
  sub->callback([o, action] { *action = [o] { run_infer(*o); }; });
}

}  // namespace stal3d::cli
