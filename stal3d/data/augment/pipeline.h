#pragma once
// The ordered augmentation list of a dataset config, e.g.
//   [{"name": "random_world_flip", "axes": ["x", "y"]},
//    {"name": "random_world_rotation", "angle": [-0.785398, 0.785398]},
//    {"name": "random_world_scaling", "scale": [0.95, 1.05]},
//    {"name": "random_object_scaling", "scale": [0.75, 0.95]},
//    {"name": "curriculum", "update_epochs": [5, 10, 20, 25], "scale": 1.1}]
// Names: random_world_flip, random_world_rotation, random_world_scaling, random_object_scaling
// (ROS), normalize_object_size (SN), random_object_rotation, gt_sampling, and curriculum (no step
// of its own: the intensity update of set_epoch). configs/README.md lists every key.

#include <nlohmann/json.hpp>

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "stal3d/data/augment/augmentation.h"
#include "stal3d/data/frame.h"

namespace stal3d::data {

class Dataset;

class AugmentationPipeline {
 public:
  // `list`: a JSON array of step objects; `source` names the config in errors; `database_source`
  // is the dataset gt_sampling builds its database from (required when the list has gt_sampling).
  // Per-class settings (normalize_object_size / gt_sampling by class name) use the class names of
  // database_source's config; the second form passes them explicitly.
  AugmentationPipeline(const nlohmann::json& list, const std::string& source, const Dataset* database_source = nullptr);
  AugmentationPipeline(const nlohmann::json& list, const std::string& source, std::vector<std::string> class_names,
                       const Dataset* database_source = nullptr);
  void apply(Frame& frame, std::mt19937_64& rng) const;   // in order
  void set_epoch(int64_t epoch);                           // curriculum intensity update
  bool empty() const { return steps_.empty(); }

  // SCALE^k with k = the number of update epochs <= the epoch set last (1 without a curriculum):
  // the reference mutates its config in place at each update, so enlargements compound.
  double intensity() const { return intensity_; }
  std::vector<std::string> step_names() const;
  const augment::Augmentation& step(size_t i) const { return *steps_.at(i); }

 private:
  std::vector<std::unique_ptr<augment::Augmentation>> steps_;
  std::vector<int64_t> update_epochs_;
  double update_scale_ = 1.0;
  double intensity_ = 1.0;
};

// The pipeline of a dataset's own config (augmentations, class names; gt_sampling from `dataset`).
std::shared_ptr<AugmentationPipeline> make_augmentation_pipeline(const Dataset& dataset);

}  // namespace stal3d::data
