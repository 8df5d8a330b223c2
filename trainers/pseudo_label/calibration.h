#pragma once
// Pseudo-label thresholds calibrated once on labelled data (config::ThresholdRule::kSourcePrecision):
// the Stage-I model labels the source val split, and per class the positive threshold is the lowest
// score at which the detections scoring at least that much are right (3-D IoU 0.7 car / 0.5) at
// rate `pos_precision`, the negative threshold the same at `neg_precision`. The same thresholds then
// serve every round and every method started from those weights, so no row sets its own (the
// quantile rule's weakness: on a cluttered target it keeps a fixed share of mostly false boxes).

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "stal3d/trainers/pseudo_label/quality.h"
#include "stal3d/trainers/pseudo_label/thresholds.h"

namespace stal3d::trainers {

struct ScoreAtPrecision {
  double score = 0;      // the threshold (detections with score >= it)
  double precision = 0;  // what they reach
  double recall = 0;     // of the class's ground truth
};

// The lowest score s such that the detections with score >= s (ties included) have precision
// >= `precision`; nothing when no such score exists (no detections, or never that precise).
std::optional<ScoreAtPrecision> score_at_precision(const ClassMatches& matches, double precision);

struct PrecisionCalibration {
  struct Class {
    int64_t cls = 0;
    int64_t num_gt = 0;
    int64_t num_detections = 0;
    std::optional<ScoreAtPrecision> pos, neg;  // nothing: the fallback value was kept
  };
  PseudoLabelThresholds thresholds;  // one value per class
  std::vector<Class> classes;
};

// Per class of `matches` (1-based, in order): pos / neg from score_at_precision, the class's
// `fallback` value where a precision is never reached, and neg capped at pos. The precision lists
// hold one value or one per class, each in (0, 1], neg_precision <= pos_precision.
PrecisionCalibration precision_thresholds(const std::vector<ClassMatches>& matches,
                                          const std::vector<double>& pos_precision,
                                          const std::vector<double>& neg_precision,
                                          const PseudoLabelThresholds& fallback);

// {"Car": {"num_gt", "detections", "pos": {score, precision, recall} | "fallback", "neg": ...}, ...,
//  "thresholds": {"pos": [...], "neg": [...]}}
nlohmann::json calibration_json(const PrecisionCalibration& c, const std::vector<std::string>& class_names);

}  // namespace stal3d::trainers
