#pragma once
// LiDAR frames of layouts other than KITTI's (nuScenes, Argoverse 2, SUSTechPOINTS as
// ../shared/data/real keeps them), read into the sensor's frame with +x forward as KITTI's.
// Both `dataset-stats` (their statistics) and `import-frames` (a KITTI-layout copy a model can be
// run on and scored against) read them here, so the two see the same points and boxes.

#include <ATen/core/Tensor.h>

#include <array>
#include <string>
#include <utility>
#include <vector>

namespace stal3d::sim {

// One frame: an N x `features` float32 point file and label lines "class x y z dx dy dz yaw ..."
// in the points' frame (box centre, yaw counter-clockwise from +x; more fields may follow; '#'
// starts a comment).
struct LidarFrameFiles {
  LidarFrameFiles(std::string points_file, std::string labels_file, std::string rings_file = {})
      : points(std::move(points_file)), labels(std::move(labels_file)), rings(std::move(rings_file)) {}
  std::string points, labels;
  std::string rings;  // with ring files: one uint8 ring id per point, in the points' order
};

// Points and boxes are moved by -sensor_origin and then turned by yaw_deg about z.
struct LidarFrameLayout {
  int features = 4;
  double intensity_scale = 1;                   // multiplies column 3 (1/255 for 0..255 files)
  std::array<double, 3> sensor_origin{0, 0, 0};  // the LiDAR in the files' frame
  double yaw_deg = 0;
  // Points nearer to the sensor are left out: the ego vehicle's body, and the placeholders some
  // files keep for firings without a return (nuScenes keeps one point per firing, most within 0.5 m).
  double min_range = 0;
};

struct LidarFrame {
  at::Tensor raw;     // [N, features (+1 with a ring file)] double: the file's columns of the kept points
  at::Tensor points;  // [N, 4] double: x, y, z in the sensor frame, intensity scaled
  std::vector<std::array<double, 7>> boxes;  // in the sensor frame
  std::vector<std::string> names;            // KITTI's class names where they mean the same (kitti_class_name)
  int ring_column = -1;                      // the ring file's column in raw, or -1
};

// Errors name the file (and the line and field of a bad label) and what was expected. `command`
// starts each message.
void check_lidar_frame_layout(const LidarFrameLayout& layout, const char* command);
LidarFrame read_lidar_frame(const LidarFrameFiles& files, const LidarFrameLayout& layout, const char* command);

// Other datasets' class names as KITTI's where they mean the same (car, REGULAR_VEHICLE -> Car;
// pedestrian -> Pedestrian; cyclist, BICYCLIST -> Cyclist); any other name is kept as it is.
std::string kitti_class_name(const std::string& name);

}  // namespace stal3d::sim
