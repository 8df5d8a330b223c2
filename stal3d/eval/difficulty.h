#pragma once
// KITTI difficulty levels and the per-object labels of the official protocol's clean_data
// in OpenPCDet's kitti_object_eval_python: which ground truths count, which are ignored and which are not considered.

#include <cstdint>
#include <string>

#include "stal3d/data/kitti_label.h"

namespace stal3d::eval {

constexpr int kNumDifficulties = 3;  // 0 Easy, 1 Moderate, 2 Hard

struct DifficultyLimits {
  double min_height;  // 2-D box height in pixels
  int max_occlusion;
  double max_truncation;
};

DifficultyLimits difficulty_limits(int difficulty);
const char* difficulty_name(int difficulty);  // "easy", "moderate", "hard"

// Labels of clean_data.
enum ObjectLabel : int8_t {
  kNotConsidered = -1,  // other class: neither TP, FP nor FN
  kValid = 0,           // counts (GT: in #GT; detection: can be TP or FP)
  kIgnored = 1,         // may absorb a match, never counts
};

// Case-insensitive class-name comparison, as both reference evaluators do.
bool same_class(const std::string& a, const std::string& b);

// The class whose ground truths are ignored rather than missed when evaluating `cls`
// (Van for Car, Person_sitting for Pedestrian); empty when there is none.
std::string neighbour_class(const std::string& cls);

// `height_inclusive` = the official test `height <= min_height` makes a GT too hard; false
// reproduces prclibo/kitti_eval's `<` (kitti_eval_sample README).
ObjectLabel ground_truth_label(const data::KittiObject& gt, const std::string& cls, int difficulty,
                               bool height_inclusive = true);

// The height test comes before the class test, so small detections of any class are ignored (1).
ObjectLabel detection_label(const data::KittiObject& det, const std::string& cls, int difficulty);

}  // namespace stal3d::eval
