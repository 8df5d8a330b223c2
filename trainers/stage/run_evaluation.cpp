// TrainingRun's evaluations: the target val split after rounds, epochs and stages, with the KITTI
// files, a metrics record (AP, box errors, the BEV picture of the first val frame) and a log line.
#include <iomanip>
#include <sstream>

#include "stal3d/trainers/evaluation/bev_snapshot.h"
#include "stal3d/trainers/evaluation/evaluate_model.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/stage/training_run.h"
#include "stal3d/viz/bev_image.h"

namespace stal3d::trainers {
namespace {

std::string ap_text(double v) {
  std::ostringstream s;
  s << std::setprecision(4) << v;
  return s.str();
}

}  // namespace

void TrainingRun::evaluate(const std::string& name, const std::string& stage, int64_t epoch) {
  sync_statistics();
  if (is_main()) evaluate_here(name, stage, epoch);
  replicas.barrier();
}

void TrainingRun::evaluate_here(const std::string& name, const std::string& stage, int64_t epoch) {
  const auto start = std::chrono::steady_clock::now();
  EvaluateOptions eo;
  eo.classes = cfg.eval.classes;
  eo.fov_filter = cfg.eval.fov_filter;
  eo.voxels = config::voxel_grid(cfg.model, false);
  eo.out_dir = folder->path("eval/" + name);
  eo.show_progress = tty;
  set_domain(true);
  const EvaluateResult r = evaluate_model(model, target_val, eo);
  nlohmann::json entry = {{"kind", "eval"}, {"name", name}, {"stage", stage}, {"epoch", epoch},
                          {"step", run_step}, {"round", current_round()}, {"ap", r.summary}};
  for (const auto& [cls, v] : r.summary.items()) {
    entry[std::string(kApPrefix) + cls + "_bev_moderate_r40"] = v["bev"];
    entry[std::string(kApPrefix) + cls + "_3d_moderate_r40"] = v["3d"];
  }
  entry["boxes"] = r.boxes;
  for (const auto& [cls, v] : r.boxes.items()) {
    for (const char* k : {"dl", "dw", "dh"})
      if (v.contains(k)) entry[std::string(kSizePrefix) + cls + "_" + k] = v[k];
    for (const char* k : {"dz", "abs_dz", "vertical_miss_share"})
      if (v.contains(k)) entry[std::string(kCentrePrefix) + cls + "_" + k] = v[k];
  }
  entry["time/eval_s"] = seconds_since(start);
  // The first val frame, the same at every evaluation: its picture shows how the model changes.
  const std::string picture = "eval/" + name + "/bev.png";
  viz::BevView view;
  const std::vector<double>& range = eo.voxels.point_cloud_range;
  view.x_min = range[0], view.y_min = range[1], view.x_max = range[3], view.y_max = range[4];
  view.pixels_per_metre = 6;
  write_bev_snapshot(model, target_val, 0, eo.voxels, view, folder->path(picture));
  entry[kImageKey] = picture;
  append_metrics(entry);
  evals.push_back(entry);
  std::ostringstream line;
  line << "eval " << name << " on " << cfg.target.dataset.name << "/" << cfg.target.val_split
       << " (AP_BEV / AP_3D, moderate, R40):";
  for (const auto& cls : cfg.eval.classes)
    line << " " << cls << " " << ap_text(r.summary[cls]["bev"].get<double>()) << " / "
         << ap_text(r.summary[cls]["3d"].get<double>());
  say(line.str());
}

}  // namespace stal3d::trainers
