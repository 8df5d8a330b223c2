#pragma once
// The KITTI object-detection evaluation (official devkit protocol): 2-D bbox, BEV,
// 3-D and AOS average precision, R11 and R40, per class, overlap set and difficulty.
//
//   std::vector<data::FrameAnnotations> gt = load_ground_truth(label_dir, frame_ids);
//   Predictions pred = load_predictions(result_dir);
//   EvalResult r = evaluate_kitti(gt, pred);
//   double ap = r.get("Car", kStrict).ap_r40[kMetric3d][1];   // Car 3-D moderate R40

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "stal3d/data/kitti_label.h"

namespace stal3d::eval {

constexpr int kNumSamplePts = 41;  // recall positions 0, 1/40, ..., 1

enum Metric : int { kMetricBbox = 0, kMetricBev = 1, kMetric3d = 2, kMetricAos = 3 };
constexpr int kNumMetrics = 4;
const char* metric_name(int metric);  // "bbox", "bev", "3d", "aos"

enum OverlapSet : int { kStrict = 0, kLoose = 1 };
constexpr int kNumOverlapSets = 2;

// Minimum overlaps (bbox, bev, 3d) of a class for the strict and the loose set of get_official_eval_result.
struct ClassOverlaps {
  std::array<double, 3> strict{};
  std::array<double, 3> loose{};
};
// Car, Pedestrian, Cyclist, Van, Person_sitting, Truck; throws for any other class.
ClassOverlaps default_min_overlaps(const std::string& cls);

// Detections by frame id; a frame without an entry has no detections.
using Predictions = std::map<std::string, std::vector<data::KittiObject>>;

struct EvalOptions {
  std::vector<std::string> classes{"Car", "Pedestrian", "Cyclist"};
  // Minimum overlaps for classes without a default, or to replace one.
  std::map<std::string, ClassOverlaps> min_overlaps;
  bool compute_aos = true;
  // false: prclibo/kitti_eval's `<` for the GT minimum height instead of the official `<=`.
  bool gt_min_height_inclusive = true;
};

// One precision curve with the statistics behind it.
struct PrCurve {
  std::vector<double> thresholds;                 // score thresholds, <= 41, descending
  std::vector<int64_t> tp, fp, fn;                // per threshold
  std::array<double, kNumSamplePts> precision{};  // interpolated, 0 beyond the thresholds
  double ap_r11 = 0, ap_r40 = 0;                  // percent
};

struct ClassResult {
  std::string cls;
  int overlap_set = kStrict;
  std::array<double, 3> min_overlap{};                     // bbox, bev, 3d
  std::array<int64_t, 3> num_gt{};                         // valid GTs per difficulty
  std::array<std::array<PrCurve, 3>, kNumMetrics> curves;  // [metric][difficulty]
  std::array<std::array<double, 3>, kNumMetrics> ap_r11{}, ap_r40{};
};

struct EvalResult {
  int64_t num_frames = 0;
  std::vector<std::string> classes;
  std::vector<ClassResult> results;  // class-major, strict then loose
  bool has_aos = true;
  // Mean over the classes: [overlap set][metric][difficulty].
  std::array<std::array<std::array<double, 3>, kNumMetrics>, kNumOverlapSets> mean_r11{},
      mean_r40{};

  const ClassResult& get(const std::string& cls, int overlap_set = kStrict) const;
};

// Frames are matched by id; a prediction frame id missing from `gt` is an error.
EvalResult evaluate_kitti(const std::vector<data::FrameAnnotations>& gt, const Predictions& pred,
                          const EvalOptions& options = {});

// The protocol's pieces, exposed for tests.
// Score thresholds sampling recall at 41 positions from the TP scores (any order).
std::vector<double> recall_thresholds(std::vector<double> tp_scores, int64_t num_gt);
double ap_r40(const std::array<double, kNumSamplePts>& precision);  // mean of slots 1..40, percent
double ap_r11(
    const std::array<double, kNumSamplePts>& precision);  // mean of slots 0,4,..,40, percent

}  // namespace stal3d::eval
