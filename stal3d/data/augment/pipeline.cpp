#include "stal3d/data/augment/pipeline.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>

#include "stal3d/data/augment/gt_sampling.h"
#include "stal3d/data/augment/object_rotation.h"
#include "stal3d/data/augment/object_scaling.h"
#include "stal3d/data/augment/object_size_normalization.h"
#include "stal3d/data/augment/world_flip.h"
#include "stal3d/data/augment/world_rotation.h"
#include "stal3d/data/augment/world_scaling.h"
#include "stal3d/data/dataset.h"

namespace stal3d::data {
namespace {

using namespace augment;

int64_t class_id(const std::vector<std::string>& names, const std::string& name) {
  auto it = std::find(names.begin(), names.end(), name);
  TORCH_CHECK(it != names.end(), "augmentations: class '", name, "' is not one of the dataset's classes");
  return (it - names.begin()) + 1;
}

template <typename T>
std::map<int64_t, T> by_id(const std::map<std::string, T>& by_name, const std::vector<std::string>& names) {
  std::map<int64_t, T> out;
  for (const auto& [name, value] : by_name) out[class_id(names, name)] = value;
  return out;
}

// Builds one step; `names` turns per-class settings into class ids.
struct StepBuilder {
  const std::vector<std::string>& names;
  const Dataset* database_source;

  std::unique_ptr<Augmentation> operator()(const WorldFlipConfig& c) const { return std::make_unique<WorldFlip>(c.axes); }
  std::unique_ptr<Augmentation> operator()(const WorldRotationConfig& c) const {
    return std::make_unique<WorldRotation>(c.angle);
  }
  std::unique_ptr<Augmentation> operator()(const WorldScalingConfig& c) const {
    return std::make_unique<WorldScaling>(c.scale);
  }
  std::unique_ptr<Augmentation> operator()(const ObjectScalingConfig& c) const {
    return std::make_unique<ObjectScaling>(c.scale, c.num_tries);
  }
  std::unique_ptr<Augmentation> operator()(const ObjectRotationConfig& c) const {
    return std::make_unique<ObjectRotation>(c.angle, c.prob, c.num_tries);
  }
  std::unique_ptr<Augmentation> operator()(const SizeNormalizationConfig& c) const {
    std::map<int64_t, std::array<double, 3>> res = by_id(c.size_res, names);
    if (c.every_class) {
      const int64_t k = names.empty() ? 64 : static_cast<int64_t>(names.size());
      for (int64_t id = 1; id <= k; ++id) res[id] = *c.every_class;
    }
    return std::make_unique<ObjectSizeNormalization>(res);
  }
  std::unique_ptr<Augmentation> operator()(const GtSamplingConfig& c) const {
    TORCH_CHECK(database_source, "augmentations: gt_sampling needs a dataset to build its database from");
    const std::map<int64_t, int64_t> groups = by_id(c.sample_groups, names);
    std::map<int64_t, int64_t> min_points = by_id(c.min_points, names);
    if (c.min_points.empty())
      for (const auto& kv : groups) min_points[kv.first] = c.min_points_every_class;
    auto db = std::make_shared<const GtDatabase>(GtDatabase::build(*database_source, min_points));
    return std::make_unique<GtSampling>(db, groups, c.limit_whole_scene);
  }
};

}  // namespace

AugmentationPipeline::AugmentationPipeline(const AugmentationConfig& config, const Dataset* database_source)
    : AugmentationPipeline(config,
                           database_source ? database_source->config().class_names : std::vector<std::string>{},
                           database_source) {}

AugmentationPipeline::AugmentationPipeline(const AugmentationConfig& config, std::vector<std::string> names,
                                           const Dataset* database_source) {
  const StepBuilder build{names, database_source};
  for (const StepConfig& step : config.steps) steps_.push_back(std::visit(build, step));
  if (config.curriculum) {
    update_epochs_ = config.curriculum->update_epochs;
    update_scale_ = config.curriculum->scale;
  }
}

void AugmentationPipeline::apply(Frame& frame, std::mt19937_64& rng) const {
  for (const auto& s : steps_) s->apply(frame, rng);
  wrap_headings(frame);
}

void AugmentationPipeline::set_epoch(int64_t epoch) {
  const auto k = std::count_if(update_epochs_.begin(), update_epochs_.end(), [&](int64_t e) { return e <= epoch; });
  intensity_ = std::pow(update_scale_, static_cast<double>(k));
  for (auto& s : steps_) s->set_intensity(intensity_);
}

std::vector<std::string> AugmentationPipeline::step_names() const {
  std::vector<std::string> out;
  for (const auto& s : steps_) out.push_back(s->name());
  return out;
}

std::shared_ptr<AugmentationPipeline> make_augmentation_pipeline(const Dataset& dataset) {
  return std::make_shared<AugmentationPipeline>(dataset.config().augmentations, &dataset);
}

}  // namespace stal3d::data
