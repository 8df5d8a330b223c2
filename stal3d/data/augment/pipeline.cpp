#include "stal3d/data/augment/pipeline.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>

#include "stal3d/config/json_reader.h"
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

using config::JsonObject;

augment::SymmetricRange range(JsonObject& o, const std::string& key) {
  const auto v = o.require<std::vector<double>>(key);
  TORCH_CHECK(v.size() == 2 && v[0] <= v[1], o.path(), ".", key, ": expected [low, high] with low <= high, got ",
              v.size(), " values");
  return {v[0], v[1]};
}

int64_t class_index(const std::vector<std::string>& names, const std::string& name, const std::string& where) {
  TORCH_CHECK(!names.empty(), where, ": per-class settings need the dataset's class names (construct the pipeline "
              "with class_names or a database_source)");
  auto it = std::find(names.begin(), names.end(), name);
  TORCH_CHECK(it != names.end(), where, ": unknown class '", name, "'");
  return (it - names.begin()) + 1;
}

// {"Car": value, ...} read through the JsonObject so unknown keys stay errors.
template <typename T>
std::map<int64_t, T> per_class(JsonObject& o, const std::string& key, const nlohmann::json& raw,
                               const std::vector<std::string>& names) {
  std::map<int64_t, T> out;
  JsonObject m = o.object(key);
  for (const auto& item : raw.at(key).items()) {
    if (item.key().rfind('_', 0) == 0) continue;
    out[class_index(names, item.key(), m.path() + "." + item.key())] = m.require<T>(item.key());
  }
  m.finish();
  return out;
}

}  // namespace

AugmentationPipeline::AugmentationPipeline(const nlohmann::json& list, const std::string& source,
                                           const Dataset* database_source)
    : AugmentationPipeline(list, source,
                           database_source ? database_source->config().class_names : std::vector<std::string>{},
                           database_source) {}

AugmentationPipeline::AugmentationPipeline(const nlohmann::json& list, const std::string& source,
                                           std::vector<std::string> names, const Dataset* database_source) {
  if (list.is_null()) return;
  TORCH_CHECK(list.is_array(), source, ": expected an array of augmentation steps, got ", list.type_name());
  bool have_curriculum = false;
  for (size_t i = 0; i < list.size(); ++i) {
    const nlohmann::json& raw = list[i];
    JsonObject o(raw, source + "[" + std::to_string(i) + "]");
    const std::string name = o.require<std::string>("name");
    if (!o.get<bool>("enabled", true)) {  // DISABLE_AUG_LIST
      continue;
    }
    std::unique_ptr<augment::Augmentation> step;
    if (name == "random_world_flip") {
      std::vector<char> axes;
      for (const auto& a : o.get<std::vector<std::string>>("axes", {"x", "y"})) {
        TORCH_CHECK(a == "x" || a == "y", o.path(), ".axes: expected \"x\" or \"y\", got \"", a, "\"");
        axes.push_back(a[0]);
      }
      step = std::make_unique<augment::WorldFlip>(axes);
    } else if (name == "random_world_rotation") {
      step = std::make_unique<augment::WorldRotation>(range(o, "angle"));
    } else if (name == "random_world_scaling") {
      step = std::make_unique<augment::WorldScaling>(range(o, "scale"));
    } else if (name == "random_object_scaling") {
      const auto r = range(o, "scale");
      TORCH_CHECK(r.lo > 0, o.path(), ".scale: factors must be positive");
      const int64_t tries = o.get<int64_t>("num_tries", 50);
      TORCH_CHECK(tries > 0, o.path(), ".num_tries: must be positive");
      step = std::make_unique<augment::ObjectScaling>(r, tries);
    } else if (name == "random_object_rotation") {
      const auto r = range(o, "angle");
      const double prob = o.get<double>("prob", 1.0);
      TORCH_CHECK(prob >= 0 && prob <= 1, o.path(), ".prob: expected a probability in [0, 1], got ", prob);
      const int64_t tries = o.get<int64_t>("num_tries", 50);
      TORCH_CHECK(tries > 0, o.path(), ".num_tries: must be positive");
      step = std::make_unique<augment::ObjectRotation>(r, prob, tries);
    } else if (name == "normalize_object_size") {
      std::map<int64_t, std::array<double, 3>> res;
      auto to3 = [&](const std::vector<double>& v, const std::string& where) {
        TORCH_CHECK(v.size() == 3, where, ": expected 3 residuals (l, w, h), got ", v.size());
        return std::array<double, 3>{v[0], v[1], v[2]};
      };
      if (raw.contains("size_res") && raw.at("size_res").is_object()) {
        for (const auto& [cls, v] : per_class<std::vector<double>>(o, "size_res", raw, names))
          res[cls] = to3(v, o.path() + ".size_res");
      } else {
        // One residual for every class (the reference's single-class form).
        const auto r = to3(o.require<std::vector<double>>("size_res"), o.path() + ".size_res");
        const int64_t k = names.empty() ? 64 : static_cast<int64_t>(names.size());
        for (int64_t c = 1; c <= k; ++c) res[c] = r;
      }
      step = std::make_unique<augment::ObjectSizeNormalization>(res);
    } else if (name == "gt_sampling") {
      TORCH_CHECK(database_source, o.path(), ": gt_sampling needs a dataset to build its database from "
                  "(database_source)");
      const auto groups = per_class<int64_t>(o, "sample_groups", raw, names);
      std::map<int64_t, int64_t> min_points;
      if (raw.contains("min_points") && raw.at("min_points").is_object()) {
        min_points = per_class<int64_t>(o, "min_points", raw, names);
      } else {
        const int64_t mp = o.get<int64_t>("min_points", 5);
        for (const auto& kv : groups) min_points[kv.first] = mp;
      }
      const bool limit = o.get<bool>("limit_whole_scene", true);
      auto db = std::make_shared<const augment::GtDatabase>(augment::GtDatabase::build(*database_source, min_points));
      step = std::make_unique<augment::GtSampling>(db, groups, limit);
    } else if (name == "curriculum") {
      TORCH_CHECK(!have_curriculum, o.path(), ": only one curriculum entry is allowed");
      have_curriculum = true;
      update_epochs_ = o.require<std::vector<int64_t>>("update_epochs");
      update_scale_ = o.require<double>("scale");
      TORCH_CHECK(update_scale_ > 0, o.path(), ".scale: must be positive, got ", update_scale_);
    } else {
      TORCH_CHECK(false, o.path(), ".name: unknown augmentation '", name,
                  "' (expected random_world_flip, random_world_rotation, random_world_scaling, random_object_scaling, "
                  "normalize_object_size, random_object_rotation, gt_sampling or curriculum)");
    }
    o.finish();
    if (step) steps_.push_back(std::move(step));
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
  return std::make_shared<AugmentationPipeline>(dataset.config().augmentations,
                                                dataset.config().name + ": augmentations", &dataset);
}

}  // namespace stal3d::data
