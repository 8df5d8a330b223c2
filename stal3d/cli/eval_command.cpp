// `stal3d eval`: the KITTI evaluation of a result folder against KITTI labels (--gt + --pred), or of
// a trained checkpoint on an experiment's target val split (--config + --checkpoint); prints the
// OpenPCDet-style table and optionally writes every number as JSON.

#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "stal3d/cli/commands.h"
#include "stal3d/cli/precision_option.h"
#include "stal3d/common/atomic_file.h"
#include "stal3d/eval/ap_ceiling.h"
#include "stal3d/eval/bootstrap.h"
#include "stal3d/eval/box_errors.h"
#include "stal3d/eval/detection_counts.h"
#include "stal3d/eval/eval_io.h"
#include "stal3d/eval/eval_table.h"
#include "stal3d/eval/kitti_eval.h"
#include "stal3d/trainers/evaluation/evaluate_checkpoint.h"

namespace stal3d::cli {
namespace {

struct EvalCommandOptions {
  std::string gt_root;
  std::string split = "val";
  std::string frames_file;
  std::string pred_dir;
  std::string classes = "Car,Pedestrian,Cyclist";
  std::string json_path;
  bool quirk_r11_height = false;
  // Model mode.
  std::string config;
  std::string checkpoint;
  std::vector<std::string> overrides;
  std::string precision;
  std::string out_dir;
  // Counts at an operating point (eval/detection_counts.h), for test sets too small for an AP.
  std::vector<double> counts_at;  // score thresholds
  double counts_iou = 0.5;
  double counts_max_distance = 0;  // 0 = no limit
  // The frame bootstrap (eval/bootstrap.h): resamples, their seed, the class, and result folders
  // evaluated on the same draws as --pred, each reported as its difference to --pred.
  int bootstrap = 0;
  std::uint64_t bootstrap_seed = 0;
  std::string bootstrap_class = "Car";
  std::vector<std::string> paired_with;
};

// The bootstrap's lines and JSON: each set's moderate R40 AP with its frame-resample spread, and
// each paired set's difference to the first.
nlohmann::json report_bootstrap(const EvalCommandOptions& o, const std::vector<data::FrameAnnotations>& gt,
                                const eval::Predictions& pred, const eval::EvalOptions& options) {
  std::vector<eval::Predictions> sets{pred};
  for (const std::string& dir : o.paired_with) sets.push_back(eval::load_predictions(dir));
  eval::BootstrapOptions bo;
  bo.resamples = o.bootstrap;
  bo.seed = o.bootstrap_seed;
  bo.cls = o.bootstrap_class;
  const eval::BootstrapResult r = eval::bootstrap_ap(gt, sets, options, bo);
  std::cout << fmt::format("frame bootstrap: {} resamples of the {} frames (seed {}), {} moderate R40, strict overlaps; "
                           "AP (sd, 95 % interval)\n",
                           bo.resamples, r.num_frames, bo.seed, bo.cls);
  const auto cell = [](double v, const eval::Spread& s, bool sign) {
    return fmt::format(sign ? "{:+.2f} ({:.2f}, [{:+.2f}, {:+.2f}])" : "{:.2f} ({:.2f}, [{:.2f}, {:.2f}])", v, s.sd, s.lo,
                       s.hi);
  };
  const auto spread_json = [](double v, const eval::Spread& s) {
    return nlohmann::json{{"value", v}, {"sd", s.sd}, {"lo95", s.lo}, {"hi95", s.hi}};
  };
  nlohmann::json j = {{"resamples", bo.resamples}, {"seed", bo.seed}, {"class", bo.cls}, {"num_frames", r.num_frames},
                      {"sets", nlohmann::json::array()}};
  for (size_t k = 0; k < sets.size(); ++k) {
    const std::string name = k == 0 ? o.pred_dir : o.paired_with[k - 1];
    const auto sp = r.spread(k);
    std::cout << fmt::format("  {}: BEV {}  3D {}\n", name, cell(r.ap[k][0], sp[0], false), cell(r.ap[k][1], sp[1], false));
    nlohmann::json set = {{"pred", name}, {"bev", spread_json(r.ap[k][0], sp[0])}, {"3d", spread_json(r.ap[k][1], sp[1])}};
    if (k > 0) {
      const auto d = r.difference(k);
      const auto ds = r.difference_spread(k);
      std::cout << fmt::format("    minus --pred: BEV {}  3D {}\n", cell(d[0], ds[0], true), cell(d[1], ds[1], true));
      set["minus_pred"] = {{"bev", spread_json(d[0], ds[0])}, {"3d", spread_json(d[1], ds[1])}};
    }
    j["sets"].push_back(set);
  }
  return j;
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');) {
    const auto b = item.find_first_not_of(" \t");
    if (b == std::string::npos) continue;
    out.push_back(item.substr(b, item.find_last_not_of(" \t") - b + 1));
  }
  return out;
}

void run_eval(const EvalCommandOptions& o) {
  if (!o.config.empty()) {
    TORCH_CHECK(!o.checkpoint.empty(), "--config needs --checkpoint (the model to evaluate)");
    const std::string out = o.out_dir.empty() ? std::filesystem::path(o.checkpoint).parent_path().parent_path().string() +
                                                    "/eval/" + std::filesystem::path(o.checkpoint).stem().string()
                                              : o.out_dir;
    std::vector<std::string> overrides = o.overrides;
    append_precision_override(o.precision, &overrides);
    const auto r = trainers::evaluate_checkpoint(o.config, overrides, o.checkpoint, out);
    std::cout << eval::format_eval_table(r.result) << "wrote " << out << "/result.json\n";
    return;
  }
  TORCH_CHECK(!o.gt_root.empty() && !o.pred_dir.empty(),
              "eval needs --gt and --pred (a result folder) or --config and --checkpoint (a model)");
  const auto start = std::chrono::steady_clock::now();
  const std::vector<std::string> ids = o.frames_file.empty()
                                           ? eval::split_frame_ids(o.gt_root, o.split)
                                           : data::read_frame_ids(o.frames_file);
  const auto gt = eval::load_ground_truth(eval::resolve_label_dir(o.gt_root), ids);
  const auto pred = eval::load_predictions(o.pred_dir);
  eval::EvalOptions options;
  options.classes = split_list(o.classes);
  TORCH_CHECK(!options.classes.empty(), "--classes: no class names in '", o.classes, "'");
  options.gt_min_height_inclusive = !o.quirk_r11_height;
  // As the devkit: AOS only when the detector gives orientations (alpha -10 marks "none").
  for (const auto& [id, dets] : pred)
    for (const auto& d : dets)
      if (d.alpha == -10) options.compute_aos = false;
  const auto result = eval::evaluate_kitti(gt, pred, options);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << eval::format_eval_table(result);
  size_t num_det = 0;
  for (const auto& [id, d] : pred) num_det += d.size();
  std::cout << fmt::format("evaluated {} frames, {} detections in {:.2f} s\n", gt.size(), num_det,
                           seconds);
  // On a small test set even a perfect detector's AP is far below 100: say what the ceiling is.
  nlohmann::json ceiling = nlohmann::json::object();
  if (eval::ceiling_may_fall_short(result)) {
    const eval::EvalResult best = eval::ap_ceiling(gt, options);
    for (const std::string& cls : options.classes) {
      for (const int set : {eval::kStrict, eval::kLoose}) {
        const eval::ClassResult& c = best.get(cls, set);
        const double bev = c.ap_r40[eval::kMetricBev][1], box3d = c.ap_r40[eval::kMetric3d][1];
        ceiling[cls][set == eval::kStrict ? "strict" : "loose"] = {
            {"moderate_r40_bev", bev}, {"moderate_r40_3d", box3d}, {"moderate_r11_bev", c.ap_r11[eval::kMetricBev][1]},
            {"num_gt_moderate", c.num_gt[1]}};
        if (set == eval::kStrict && bev < 100)
          std::cout << fmt::format("{}: AP ceiling on this ground truth (its labels as detections): moderate R40 BEV "
                                   "{:.2f} / 3D {:.2f}, R11 BEV {:.2f}, from {} valid moderate object(s)\n",
                                   cls, bev, box3d, c.ap_r11[eval::kMetricBev][1], c.num_gt[1]);
      }
    }
  }
  TORCH_CHECK(o.paired_with.empty() || o.bootstrap > 0, "--paired-with needs --bootstrap N (the resamples)");
  const nlohmann::json bootstrap = o.bootstrap > 0 ? report_bootstrap(o, gt, pred, options) : nlohmann::json();
  nlohmann::json counts = nlohmann::json::array();
  for (const double score : o.counts_at) {
    for (const std::string& cls : options.classes) {
      eval::CountOptions co;
      co.cls = cls, co.min_score = score, co.bev_iou = o.counts_iou;
      if (o.counts_max_distance > 0) co.max_distance = o.counts_max_distance;
      const eval::DetectionCounts c = eval::count_detections(gt, pred, co);
      std::cout << eval::format_detection_counts(c);
      counts.push_back(eval::detection_counts_json(c));
    }
  }
  // How far the found boxes are off, apart from AP: the sizes, and the centre height that a 3-D IoU
  // of 0.7 is most sensitive to.
  const nlohmann::json boxes = eval::matched_box_errors(gt, pred, options.classes);
  for (const std::string& cls : options.classes) {
    const nlohmann::json& b = boxes[cls];
    std::cout << fmt::format("{}: {} of {} ground-truth boxes matched at BEV IoU 0.5", cls, b["matched"].get<int64_t>(),
                             b["num_gt"].get<int64_t>());
    if (b.contains("dl"))
      std::cout << fmt::format("; pred - gt: dl {:+.3f} dw {:+.3f} dh {:+.3f} m, centre height {:+.3f} m (mean |.| {:.3f})",
                               b["dl"].get<double>(), b["dw"].get<double>(), b["dh"].get<double>(),
                               b["dz"].get<double>(), b["abs_dz"].get<double>());
    if (b.contains("vertical_miss_share"))
      std::cout << fmt::format("; {} of {} footprints at BEV IoU >= 0.7 miss 3-D IoU 0.7 by their height",
                               b["vertical_miss"].get<int64_t>(), b["footprint_07"].get<int64_t>());
    std::cout << "\n";
  }
  if (!o.json_path.empty()) {
    nlohmann::json j = eval::eval_result_to_json(result);
    j["boxes"] = boxes;
    if (!counts.empty()) j["counts"] = counts;
    if (!ceiling.empty()) j["ap_ceiling"] = ceiling;
    if (!bootstrap.is_null()) j["bootstrap"] = bootstrap;
    write_file_atomic(o.json_path, j.dump(2) + "\n");
    std::cout << "wrote " << o.json_path << "\n";
  }
}

}  // namespace

void register_eval(CLI::App& app, Action* action) {
  auto options = std::make_shared<EvalCommandOptions>();
  CLI::App* sub =
      app.add_subcommand("eval", "KITTI AP (R11/R40; bbox, BEV, 3D, AOS) of a result folder");
  sub->add_option(
         "--gt", options->gt_root,
         "KITTI data root (training/label_2 or label_2 inside, and ImageSets/) or a label folder");
  auto* split = sub->add_option("--split", options->split, "split name: <gt>/ImageSets/<split>.txt")
                    ->capture_default_str();
  sub->add_option("--frames", options->frames_file,
                  "frame-id list (one id per line) instead of --split")
      ->excludes(split);
  sub->add_option("--pred", options->pred_dir, "KITTI result folder (<frame id>.txt, 16 fields)");
  sub->add_option("--config", options->config, "experiment config: evaluate --checkpoint on its target val split");
  sub->add_option("--checkpoint", options->checkpoint, "checkpoint written by stal3d train");
  sub->add_option("--set", options->overrides, "override an experiment config value: key.sub=value");
  add_precision_option(sub, &options->precision);
  sub->add_option("--out", options->out_dir, "model mode: output folder (default <run>/eval/<checkpoint>)");
  sub->add_option("--classes", options->classes, "comma-separated classes")->capture_default_str();
  sub->add_option("--json", options->json_path, "also write every number to this JSON file");
  sub->add_option("--counts-at", options->counts_at,
                  "score thresholds: also count found ground truth and false positives there (BEV IoU --counts-iou)")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--counts-iou", options->counts_iou, "BEV IoU of a match for --counts-at")
      ->check(CLI::Range(0.01, 1.0))->capture_default_str();
  sub->add_option("--counts-max-distance", options->counts_max_distance,
                  "--counts-at leaves out boxes and detections farther than this (m, BEV; 0 = none)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--bootstrap", options->bootstrap,
                  "also resample the frames N times (with replacement) and give each AP's spread over them")
      ->check(CLI::Range(1, 100000));
  sub->add_option("--bootstrap-seed", options->bootstrap_seed, "seed of the resamples")->capture_default_str();
  sub->add_option("--bootstrap-class", options->bootstrap_class, "class of the bootstrapped AP")->capture_default_str();
  sub->add_option("--paired-with", options->paired_with,
                  "result folder evaluated on the same resamples as --pred, reported as its difference to it "
                  "(repeatable; needs --bootstrap)");
  sub->add_flag("--r11-height-quirk", options->quirk_r11_height,
                "GT minimum height test with '<' as prclibo/kitti_eval (official: '<=')");
  sub->callback([options, action] { *action = [options] { run_eval(*options); }; });
}

}  // namespace stal3d::cli
