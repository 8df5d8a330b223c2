#pragma once
// Per-dataset configuration (configs/datasets/*.json): layout, classes and their mapping, the
// cross-dataset z shift (ST3D's SHIFT_COOR), point features, range and label filters, and the augmentation
// steps (augment/augmentation_config.h), all checked when the file is read.

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "stal3d/data/augment/augmentation_config.h"

namespace stal3d::data {

struct DatasetConfig {
  std::string name, format;               // format "kitti" | "custom"
  std::string root;                       // relative roots are relative to the working directory
  std::vector<std::string> class_names;   // training classes; id = index + 1
  std::map<std::string, std::string> class_map;  // raw label name -> training class (unlisted, non-class names: not trained)
  std::array<double, 3> shift_coor{0, 0, 0};
  std::vector<std::string> point_features;      // e.g. {"x","y","z"} or {"x","y","z","intensity"}
  std::vector<double> point_cloud_range;        // 6 values
  int64_t min_points_in_gt = 1; bool fov_points_only = false; bool skip_bad_frames = false;
  std::string train_split = "train", val_split = "val";
  AugmentationConfig augmentations;             // the ordered list

  // Columns of the point files, in file order (kitti: x, y, z, intensity). point_features picks
  // from these by name.
  std::vector<std::string> raw_point_features{"x", "y", "z", "intensity"};
  // Label names that may appear but are not trained (besides class_map keys and class_names).
  // Any other name in a label file is an error. kitti: the KITTI names (Van, Truck, Misc, ...).
  std::vector<std::string> other_names;
  // Drop boxes none of whose 8 corners lies in point_cloud_range (REMOVE_OUTSIDE_BOXES).
  bool remove_outside_boxes = true;
  // Image size of the camera used for FOV filtering (kitti) and custom datasets' virtual camera.
  int64_t image_width = 1242, image_height = 375;

  // Index of a raw label name's training class (1..K), or 0 when it is known but not trained.
  // Throws for unknown names, naming `where`.
  int64_t class_id(const std::string& raw_name, const std::string& where) const;
  // Column indices of point_features in raw_point_features.
  std::vector<int64_t> feature_columns() const;
};

// The KITTI object label names (Car, Van, Truck, Pedestrian, Person_sitting, Cyclist, Tram, Misc,
// DontCare).
const std::vector<std::string>& kitti_label_names();

DatasetConfig parse_dataset_config(const nlohmann::json& json, const std::string& source);
DatasetConfig load_dataset_config(const std::string& path);

}  // namespace stal3d::data
