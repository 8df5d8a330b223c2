#include "stal3d/eval/difficulty.h"

#include <c10/util/Exception.h>

#include <cctype>
#include <cmath>

namespace stal3d::eval {

DifficultyLimits difficulty_limits(int difficulty) {
  static const DifficultyLimits kLimits[kNumDifficulties] = {
      {40.0, 0, 0.15}, {25.0, 1, 0.30}, {25.0, 2, 0.50}};
  TORCH_CHECK(difficulty >= 0 && difficulty < kNumDifficulties,
              "difficulty must be 0 (easy), 1 (moderate) or 2 (hard), got ", difficulty);
  return kLimits[difficulty];
}

const char* difficulty_name(int difficulty) {
  static const char* const kNames[kNumDifficulties] = {"easy", "moderate", "hard"};
  TORCH_CHECK(difficulty >= 0 && difficulty < kNumDifficulties,
              "difficulty must be 0, 1 or 2, got ", difficulty);
  return kNames[difficulty];
}

bool same_class(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  }
  return true;
}

std::string neighbour_class(const std::string& cls) {
  if (same_class(cls, "Car")) return "Van";
  if (same_class(cls, "Pedestrian")) return "Person_sitting";
  return "";
}

ObjectLabel ground_truth_label(const data::KittiObject& gt, const std::string& cls, int difficulty,
                               bool height_inclusive) {
  const DifficultyLimits lim = difficulty_limits(difficulty);
  const double height = gt.bbox[3] - gt.bbox[1];
  const bool too_small = height_inclusive ? height <= lim.min_height : height < lim.min_height;
  const bool too_hard =
      gt.occluded > lim.max_occlusion || gt.truncated > lim.max_truncation || too_small;
  if (same_class(gt.type, cls)) return too_hard ? kIgnored : kValid;
  const std::string neighbour = neighbour_class(cls);
  if (!neighbour.empty() && same_class(gt.type, neighbour)) return kIgnored;
  return kNotConsidered;
}

ObjectLabel detection_label(const data::KittiObject& det, const std::string& cls, int difficulty) {
  const double height = std::fabs(det.bbox[3] - det.bbox[1]);
  if (height < difficulty_limits(difficulty).min_height) return kIgnored;
  return same_class(det.type, cls) ? kValid : kNotConsidered;
}

}  // namespace stal3d::eval
