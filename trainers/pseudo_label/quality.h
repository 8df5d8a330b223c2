#pragma once
// Pseudo-label quality against the target's ground truth (logged per round where the target has
// labels for evaluation; the labels never enter training): per class, the positive pseudo-labels are
// matched greedily by descending score to the not yet matched ground-truth box of that class with the
// highest 3-D IoU, a match needing IoU >= the class's threshold. Ignored pseudo-labels are counted
// apart: how many there are, and how many of the ground-truth boxes the positives missed they cover
// (matched the same greedy way against those left-over boxes).

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "stal3d/trainers/pseudo_label/pseudo_label_set.h"

namespace stal3d::trainers {

// Ground-truth boxes of one frame, same (LiDAR) frame as the pseudo-labels.
struct GtBoxes {
  at::Tensor boxes;    // [G, 7]
  at::Tensor classes;  // [G] int64, 1-based
};
using GtBoxMap = std::map<std::string, GtBoxes>;

struct QualityOptions {
  // 3-D IoU of a match per 1-based class id (Car 0.7, Pedestrian 0.5, Cyclist 0.5); one value
  // applies to every class.
  std::vector<double> iou_thresholds{0.7, 0.5, 0.5};
  int64_t num_classes = 3;
};

struct ClassQuality {
  int64_t cls = 0;
  double iou_thresh = 0;
  int64_t num_gt = 0;
  int64_t num_positive = 0;
  int64_t tp = 0, fp = 0, fn = 0;
  int64_t num_ignored = 0;
  int64_t ignored_on_missed_gt = 0;  // missed ground-truth boxes covered by an ignored pseudo-label
  double precision = 0;              // tp / num_positive (0 without positives)
  double recall = 0;                 // tp / num_gt (0 without ground truth)
};

struct PseudoLabelQuality {
  std::vector<ClassQuality> classes;  // class 1..num_classes
  ClassQuality total;                 // summed counts (cls 0), micro-averaged precision and recall
};

// Every frame of `gt` is evaluated (no pseudo-labels = nothing detected); a pseudo-labelled frame
// missing from `gt` and a class id outside 1..num_classes are errors.
PseudoLabelQuality pseudo_label_quality(const PseudoLabelMap& labels, const GtBoxMap& gt,
                                        const QualityOptions& options = {});

// Every positive pseudo-label of one class with its score and whether the matching above matched it
// (calibration of thresholds against labelled data).
struct ScoredMatch {
  float score = 0;
  bool matched = false;
};
struct ClassMatches {
  int64_t cls = 0;
  int64_t num_gt = 0;
  std::vector<ScoredMatch> detections;  // frame by frame, descending score within a frame
};

// Per class 1..num_classes, under the same matching and the same input checks as pseudo_label_quality.
std::vector<ClassMatches> positive_matches(const PseudoLabelMap& labels, const GtBoxMap& gt,
                                           const QualityOptions& options = {});

}  // namespace stal3d::trainers
