#pragma once
// KITTI object labels (label_2/*.txt) and result files: one object per line,
// type truncated occluded alpha x1 y1 x2 y2 h w l x y z ry [score].

#include <array>
#include <string>
#include <vector>

namespace stal3d::data {

struct KittiObject {
  std::string type;
  double truncated = 0;
  int occluded = 0;
  double alpha = 0;
  std::array<double, 4> bbox{};  // x1 y1 x2 y2, pixels
  double h = 0, w = 0, l = 0;
  double x = 0, y = 0, z = 0;    // bottom centre, rectified camera frame
  double ry = 0;
  double score = 1;              // 16th field of result files; 1 for ground truth
  bool has_score = false;

  // (x, y, z, l, h, w, ry) as camera_box_to_lidar expects it.
  std::array<double, 7> camera_box() const { return {x, y, z, l, h, w, ry}; }
  void set_camera_box(const std::array<double, 7>& b) {
    x = b[0], y = b[1], z = b[2], l = b[3], h = b[4], w = b[5], ry = b[6];
  }
};

// Parses a label or result file; errors name the file, the line and the field.
std::vector<KittiObject> load_kitti_objects(const std::string& path);
KittiObject parse_kitti_object(const std::string& line, const std::string& file, int line_no);

// Ground truth: load_kitti_objects plus check_label_object on every line. Result files (a model's
// boxes, scored however bad they are) are read with load_kitti_objects alone.
std::vector<KittiObject> load_kitti_labels(const std::string& path);
// A labelled object (not DontCare, which KITTI fills with -1 sizes at -1000 m) has its
// location and sizes within io/input_limits.h; errors name the file, the line and the field.
void check_label_object(const KittiObject& object, const std::string& file, int line_no);

// The ground truth of one frame (all label lines, DontCare included).
struct FrameAnnotations {
  std::string frame_id;
  std::vector<KittiObject> objects;
};

}  // namespace stal3d::data
