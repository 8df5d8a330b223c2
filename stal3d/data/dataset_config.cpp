#include "stal3d/data/dataset_config.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "stal3d/io/json_reader.h"

namespace stal3d::data {
namespace {

bool contains(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

std::string join(const std::vector<std::string>& v) {
  std::ostringstream s;
  for (size_t i = 0; i < v.size(); ++i) s << (i ? ", " : "") << v[i];
  return s.str();
}

}  // namespace

const std::vector<std::string>& kitti_label_names() {
  static const std::vector<std::string> names{"Car",  "Van",  "Truck",   "Pedestrian", "Person_sitting",
                                              "Cyclist", "Tram", "Misc", "DontCare"};
  return names;
}

int64_t DatasetConfig::class_id(const std::string& raw, const std::string& where) const {
  std::string cls = raw;
  auto it = class_map.find(raw);
  if (it != class_map.end()) cls = it->second;
  for (size_t i = 0; i < class_names.size(); ++i)
    if (class_names[i] == cls) return static_cast<int64_t>(i) + 1;
  if (it != class_map.end() || contains(other_names, raw)) return 0;
  if (format == "kitti" && contains(kitti_label_names(), raw)) return 0;
  std::vector<std::string> known = class_names;
  for (const auto& kv : class_map) known.push_back(kv.first);
  known.insert(known.end(), other_names.begin(), other_names.end());
  if (format == "kitti") known.insert(known.end(), kitti_label_names().begin(), kitti_label_names().end());
  TORCH_CHECK(false, where, ": unknown class name '", raw, "' (expected one of: ", join(known),
              "; add it to class_map or other_names of dataset '", name, "')");
  return 0;
}

std::vector<int64_t> DatasetConfig::feature_columns() const {
  std::vector<int64_t> cols;
  for (const auto& f : point_features) {
    auto it = std::find(raw_point_features.begin(), raw_point_features.end(), f);
    TORCH_CHECK(it != raw_point_features.end(), "dataset '", name, "': point feature '", f,
                "' is not a column of the point files (raw_point_features: ", join(raw_point_features), ")");
    cols.push_back(it - raw_point_features.begin());
  }
  return cols;
}

DatasetConfig parse_dataset_config(const nlohmann::json& json, const std::string& source) {
  io::JsonObject root(json, source + ":");
  DatasetConfig c;
  c.name = root.get<std::string>("name", std::filesystem::path(source).stem().string());
  c.format = root.require<std::string>("format");
  TORCH_CHECK(c.format == "kitti" || c.format == "custom", source, ": format: expected \"kitti\" or \"custom\", got \"",
              c.format, "\"");
  c.root = root.require<std::string>("root");
  c.class_names = root.require<std::vector<std::string>>("class_names");
  TORCH_CHECK(!c.class_names.empty(), source, ": class_names: expected at least one class");
  if (root.has("class_map")) {
    const nlohmann::json& m = json.at("class_map");
    TORCH_CHECK(m.is_object(), source, ": class_map: expected an object of raw name -> class name, got ",
                m.type_name());
    io::JsonObject mo = root.object("class_map");
    for (const auto& item : m.items()) {
      if (item.key().rfind('_', 0) == 0) continue;
      const std::string target = mo.require<std::string>(item.key());
      TORCH_CHECK(contains(c.class_names, target), source, ": class_map.", item.key(), ": class '", target,
                  "' is not in class_names (", join(c.class_names), ")");
      c.class_map[item.key()] = target;
    }
    mo.finish();
  }
  if (root.has("shift_coor")) {
    const auto s = root.require<std::vector<double>>("shift_coor");
    TORCH_CHECK(s.size() == 3, source, ": shift_coor: expected 3 numbers (x, y, z), got ", s.size());
    std::copy(s.begin(), s.end(), c.shift_coor.begin());
  }
  c.raw_point_features = root.get<std::vector<std::string>>("raw_point_features", c.raw_point_features);
  TORCH_CHECK(c.raw_point_features.size() >= 3 && c.raw_point_features[0] == "x" && c.raw_point_features[1] == "y" &&
                  c.raw_point_features[2] == "z",
              source, ": raw_point_features: expected x, y, z first, got ", join(c.raw_point_features));
  c.point_features = root.get<std::vector<std::string>>("point_features", {"x", "y", "z"});
  TORCH_CHECK(c.point_features.size() >= 3 && c.point_features[0] == "x" && c.point_features[1] == "y" &&
                  c.point_features[2] == "z",
              source, ": point_features: expected x, y, z first, got ", join(c.point_features));
  for (const auto& f : c.point_features)
    TORCH_CHECK(contains(c.raw_point_features, f), source, ": point_features: '", f,
                "' is not in raw_point_features (", join(c.raw_point_features), ")");
  c.point_cloud_range = root.require<std::vector<double>>("point_cloud_range");
  TORCH_CHECK(c.point_cloud_range.size() == 6, source, ": point_cloud_range: expected 6 numbers, got ",
              c.point_cloud_range.size());
  for (int k = 0; k < 3; ++k)
    TORCH_CHECK(c.point_cloud_range[k] < c.point_cloud_range[k + 3], source, ": point_cloud_range: min ", k,
                " must be below max");
  c.min_points_in_gt = root.get<int64_t>("min_points_in_gt", c.min_points_in_gt);
  TORCH_CHECK(c.min_points_in_gt >= 0, source, ": min_points_in_gt: expected >= 0, got ", c.min_points_in_gt);
  c.fov_points_only = root.get<bool>("fov_points_only", c.fov_points_only);
  c.skip_bad_frames = root.get<bool>("skip_bad_frames", c.skip_bad_frames);
  c.remove_outside_boxes = root.get<bool>("remove_outside_boxes", c.remove_outside_boxes);
  c.train_split = root.get<std::string>("train_split", c.train_split);
  c.val_split = root.get<std::string>("val_split", c.val_split);
  c.other_names = root.get<std::vector<std::string>>("other_names", {});
  c.image_width = root.get<int64_t>("image_width", c.image_width);
  c.image_height = root.get<int64_t>("image_height", c.image_height);
  TORCH_CHECK(c.image_width > 0 && c.image_height > 0, source, ": image_width/image_height: expected positive");
  if (root.has("augmentations")) {
    (void)root.objects("augmentations");  // an array of objects, each read below
    c.augmentations = parse_augmentations(json.at("augmentations"), source + ": augmentations", c.class_names);
  }
  root.finish();
  return c;
}

DatasetConfig load_dataset_config(const std::string& path) {
  return parse_dataset_config(io::load_json_file(path), std::filesystem::path(path).filename().string());
}

}  // namespace stal3d::data
