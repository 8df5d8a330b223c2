#pragma once
// The augmentation steps of a dataset config (augmentation_config.h), built and applied in order,
// with the curriculum's intensity update.

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "stal3d/data/augment/augmentation.h"
#include "stal3d/data/augment/augmentation_config.h"
#include "stal3d/data/frame.h"

namespace stal3d::data {

class Dataset;

class AugmentationPipeline {
 public:
  // `database_source` is the dataset gt_sampling builds its database from (required when the
  // config has gt_sampling). Per-class settings (normalize_object_size / gt_sampling by class
  // name) become class ids by the class names of database_source's config; the second form
  // passes them explicitly.
  explicit AugmentationPipeline(const AugmentationConfig& config, const Dataset* database_source = nullptr);
  AugmentationPipeline(const AugmentationConfig& config, std::vector<std::string> class_names,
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
