#pragma once
// A dataset config's augmentation list as typed, checked steps, read when the config is loaded:
//   [{"name": "random_world_flip", "axes": ["x", "y"]},
//    {"name": "random_world_rotation", "angle": [-0.785398, 0.785398]},
//    {"name": "random_world_scaling", "scale": [0.95, 1.05]},
//    {"name": "random_object_scaling", "scale": [0.75, 0.95]},
//    {"name": "curriculum", "update_epochs": [5, 10, 20, 25], "scale": 1.1}]
// Names: random_world_flip, random_world_rotation, random_world_scaling, random_object_scaling
// (ROS), normalize_object_size (SN), random_object_rotation, gt_sampling, and curriculum (no step
// of its own: the intensity update of the pipeline's set_epoch). An entry with "enabled": false is
// left out. configs/README.md lists every key.

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "stal3d/data/augment/augmentation.h"

namespace stal3d::data {

namespace augment {

struct WorldFlipConfig {
  std::vector<char> axes{'x', 'y'};
};
struct WorldRotationConfig {
  SymmetricRange angle;
};
struct WorldScalingConfig {
  SymmetricRange scale;
};
struct ObjectScalingConfig {
  SymmetricRange scale;
  int64_t num_tries = 50;
};
struct ObjectRotationConfig {
  SymmetricRange angle;
  double prob = 1.0;
  int64_t num_tries = 50;
};
// Per-class values are keyed by class name (checked against the dataset's class names).
struct SizeNormalizationConfig {
  std::map<std::string, std::array<double, 3>> size_res;  // by class
  std::optional<std::array<double, 3>> every_class;       // one residual for every class
};
struct GtSamplingConfig {
  std::map<std::string, int64_t> sample_groups;
  std::map<std::string, int64_t> min_points;  // by class; empty: min_points_every_class
  int64_t min_points_every_class = 5;
  bool limit_whole_scene = true;
};
struct CurriculumConfig {
  std::vector<int64_t> update_epochs;
  double scale = 1.0;
};

using StepConfig = std::variant<WorldFlipConfig, WorldRotationConfig, WorldScalingConfig, ObjectScalingConfig,
                                ObjectRotationConfig, SizeNormalizationConfig, GtSamplingConfig>;

}  // namespace augment

struct AugmentationConfig {
  std::vector<augment::StepConfig> steps;  // in order
  std::optional<augment::CurriculumConfig> curriculum;
};

// `list`: the JSON array (null: no steps); `source` names it in errors ("kitti.json: augmentations");
// `class_names`: the dataset's, which per-class keys must name.
AugmentationConfig parse_augmentations(const nlohmann::json& list, const std::string& source,
                                       const std::vector<std::string>& class_names);

}  // namespace stal3d::data
