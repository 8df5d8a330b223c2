#pragma once
// Counts at one operating point, for test sets too small for a stable AP (a handful of real
// frames): at a score threshold and a BEV IoU, how many ground-truth boxes of a class were found
// and how many detections of it are false positives.
//
// Detections of the class (score >= min_score) match greedily by descending score to the
// not yet matched ground-truth box of the class with the highest BEV IoU >= iou. An unmatched
// detection is a false positive unless it overlaps (BEV IoU >= iou) a box labelled as something
// else (a neighbouring class such as Van or Truck, or any other object) or lies with half its
// image box in a DontCare region: what the KITTI protocol does not count against a detector
// either. Boxes and detections farther than
// max_distance (BEV, from the sensor) are left out: what the detector cannot see.

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stal3d/eval/kitti_eval.h"

namespace stal3d::eval {

struct CountOptions {
  std::string cls = "Car";
  double min_score = 0.5;
  double bev_iou = 0.5;
  double max_distance = std::numeric_limits<double>::infinity();
};

struct DetectionCounts {
  CountOptions options;
  int64_t frames = 0;
  int64_t num_gt = 0, found_gt = 0;
  int64_t detections = 0, false_positives = 0;
  double recall() const { return num_gt ? double(found_gt) / num_gt : 0; }
  double false_positives_per_frame() const { return frames ? double(false_positives) / frames : 0; }
};

DetectionCounts count_detections(const std::vector<data::FrameAnnotations>& gt, const Predictions& pred,
                                 const CountOptions& options);

nlohmann::json detection_counts_json(const DetectionCounts& c);
std::string format_detection_counts(const DetectionCounts& c);

}  // namespace stal3d::eval
