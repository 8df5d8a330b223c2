#include "stal3d/data/augment/augmentation_config.h"

#include <c10/util/Exception.h>

#include <algorithm>

#include "stal3d/io/json_reader.h"

namespace stal3d::data {
namespace {

using io::JsonObject;
using namespace augment;

SymmetricRange range(JsonObject& o, const std::string& key) {
  const auto v = o.require<std::vector<double>>(key);
  TORCH_CHECK(v.size() == 2 && v[0] <= v[1], o.where(key), ": expected [low, high] with low <= high, got ", v.size(),
              " values");
  return {v[0], v[1]};
}

int64_t positive(JsonObject& o, const std::string& key, int64_t fallback) {
  const int64_t v = o.get<int64_t>(key, fallback);
  TORCH_CHECK(v > 0, o.where(key), ": must be positive");
  return v;
}

std::array<double, 3> residual(const std::vector<double>& v, const std::string& where) {
  TORCH_CHECK(v.size() == 3, where, ": expected 3 residuals (l, w, h), got ", v.size());
  return {v[0], v[1], v[2]};
}

// {"Car": value, ...}: every key a class of the dataset.
template <typename T>
std::map<std::string, T> per_class(JsonObject& o, const std::string& key, const std::vector<std::string>& names) {
  JsonObject m = o.object(key);
  std::map<std::string, T> out;
  for (const std::string& cls : m.keys()) {
    TORCH_CHECK(!names.empty(), m.where(cls), ": per-class settings need the dataset's class names");
    TORCH_CHECK(std::find(names.begin(), names.end(), cls) != names.end(), m.where(cls), ": unknown class '", cls,
                "'");
    out[cls] = m.require<T>(cls);
  }
  m.finish();
  return out;
}

bool is_object(const nlohmann::json& raw, const std::string& key) {
  return raw.contains(key) && raw.at(key).is_object();
}

StepConfig read_step(const std::string& name, JsonObject& o, const nlohmann::json& raw,
                     const std::vector<std::string>& names) {
  if (name == "random_world_flip") {
    WorldFlipConfig c;
    c.axes.clear();
    for (const auto& a : o.get<std::vector<std::string>>("axes", {"x", "y"})) {
      TORCH_CHECK(a == "x" || a == "y", o.where("axes"), ": expected \"x\" or \"y\", got \"", a, "\"");
      c.axes.push_back(a[0]);
    }
    return c;
  }
  if (name == "random_world_rotation") return WorldRotationConfig{range(o, "angle")};
  if (name == "random_world_scaling") return WorldScalingConfig{range(o, "scale")};
  if (name == "random_object_scaling") {
    ObjectScalingConfig c{range(o, "scale")};
    TORCH_CHECK(c.scale.lo > 0, o.where("scale"), ": factors must be positive");
    c.num_tries = positive(o, "num_tries", c.num_tries);
    return c;
  }
  if (name == "random_object_rotation") {
    ObjectRotationConfig c{range(o, "angle")};
    c.prob = o.number_in("prob", c.prob, 0, 1);
    c.num_tries = positive(o, "num_tries", c.num_tries);
    return c;
  }
  if (name == "normalize_object_size") {
    SizeNormalizationConfig c;
    if (is_object(raw, "size_res")) {
      for (const auto& [cls, v] : per_class<std::vector<double>>(o, "size_res", names))
        c.size_res[cls] = residual(v, o.where("size_res") + "." + cls);
    } else {  // one residual for every class (the reference's single-class form)
      c.every_class = residual(o.require<std::vector<double>>("size_res"), o.where("size_res"));
    }
    return c;
  }
  if (name == "gt_sampling") {
    GtSamplingConfig c;
    c.sample_groups = per_class<int64_t>(o, "sample_groups", names);
    if (is_object(raw, "min_points"))
      c.min_points = per_class<int64_t>(o, "min_points", names);
    else
      c.min_points_every_class = o.get<int64_t>("min_points", c.min_points_every_class);
    c.limit_whole_scene = o.get<bool>("limit_whole_scene", c.limit_whole_scene);
    return c;
  }
  TORCH_CHECK(false, o.where("name"), ": unknown augmentation '", name,
              "' (expected random_world_flip, random_world_rotation, random_world_scaling, random_object_scaling, "
              "normalize_object_size, random_object_rotation, gt_sampling or curriculum)");
}

}  // namespace

AugmentationConfig parse_augmentations(const nlohmann::json& list, const std::string& source,
                                       const std::vector<std::string>& names) {
  AugmentationConfig out;
  if (list.is_null()) return out;
  TORCH_CHECK(list.is_array(), source, ": expected an array of augmentation steps, got ", list.type_name());
  for (size_t i = 0; i < list.size(); ++i) {
    const nlohmann::json& raw = list[i];
    JsonObject o(raw, source + "[" + std::to_string(i) + "]");
    const std::string name = o.require<std::string>("name");
    if (!o.get<bool>("enabled", true)) continue;  // DISABLE_AUG_LIST
    if (name == "curriculum") {
      TORCH_CHECK(!out.curriculum, o.path(), ": only one curriculum entry is allowed");
      CurriculumConfig c;
      c.update_epochs = o.require<std::vector<int64_t>>("update_epochs");
      c.scale = o.require<double>("scale");
      TORCH_CHECK(c.scale > 0, o.where("scale"), ": must be positive, got ", c.scale);
      out.curriculum = c;
    } else {
      out.steps.push_back(read_step(name, o, raw, names));
    }
    o.finish();
  }
  return out;
}

}  // namespace stal3d::data
