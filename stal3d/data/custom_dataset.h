#pragma once
// Custom layout for any other sensor (Waymo / nuScenes / Lyft exports, converted real frames):
//   ROOT/points/<id>.bin   float32 little-endian, N x C, C = raw_point_features.size()
//   ROOT/points/<id>.npy   or NumPy .npy, dtype <f4 or <f8, C order, shape (N, C)
//   ROOT/labels/<id>.txt   one box per line in the sensor's LiDAR frame:
//                          x y z dx dy dz heading class     (centre, heading CCW from +x)
//                          blank lines and lines starting with '#' are skipped
//   ROOT/ImageSets/<split>.txt  optional; without it the split is every frame in points/, sorted
// A dataset without labels/ has no labels (has_labels() false: pseudo-labels only).
//
// Evaluation: annotations() turns the boxes into KITTI camera objects through a virtual front
// camera (calib(): KITTI's P2 and camera axes x right = -y_lidar, y down = -z_lidar, z = x_lidar,
// no offset), bbox = the projected corners clipped to the configured image, truncation and
// occlusion 0; untrained names keep their raw name (so they are neither Car nor a false positive).
// Boxes behind the camera project to a degenerate bbox and fall out of every difficulty.

#include "stal3d/data/dataset.h"

namespace stal3d::data {

class CustomDataset : public Dataset {
 public:
  CustomDataset(const DatasetConfig& config, const std::string& split);
  Frame load(int64_t i) const override;
  bool has_labels() const override { return has_labels_; }
  data::FrameAnnotations annotations(int64_t i) const override;
  KittiCalib calib(int64_t i) const override;

  std::string points_path(const std::string& id) const;
  std::string label_path(const std::string& id) const;

 private:
  struct Box {
    std::array<double, 7> box;
    std::string name;
  };
  std::vector<Box> read_labels(const std::string& id) const;

  std::string root_;
  bool has_labels_ = false;
};

// One custom label line "x y z dx dy dz heading class"; errors name file and line.
struct CustomLabel {
  std::array<double, 7> box{};
  std::string name;
};
std::vector<CustomLabel> load_custom_labels(const std::string& path);

// A NumPy .npy file (float32 or float64, C order, 2-D) as a [N, C] float32 tensor; errors name the
// file and what was expected.
at::Tensor load_points_npy(const std::string& path, int64_t num_features);

// Writers of the custom layout (for converters of other datasets' samples and for tests); each file
// is written atomically. points: [N, C] float32 -> ROOT/points/<id>.bin; labels -> ROOT/labels/<id>.txt
// (9 significant digits).
void write_custom_frame(const std::string& root, const std::string& id, const at::Tensor& points,
                        const std::vector<CustomLabel>& labels);
void write_custom_split(const std::string& root, const std::string& split, const std::vector<std::string>& ids);

// The virtual front camera of custom datasets.
KittiCalib virtual_front_camera();

}  // namespace stal3d::data
