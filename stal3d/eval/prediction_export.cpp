#include "stal3d/eval/prediction_export.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "stal3d/common/atomic_file.h"

namespace stal3d::eval {

bool in_camera_view(const std::array<double, 3>& p, const data::KittiCalib& calib,
                    const ImageSize& image, double margin) {
  double depth = 0;
  const Eigen::Vector2d uv = calib.rect_to_image(calib.lidar_to_rect({p[0], p[1], p[2]}), &depth);
  return uv.x() >= -margin && uv.x() < image.width + margin && uv.y() >= -margin &&
         uv.y() < image.height + margin && depth >= 0;
}

std::array<double, 4> project_camera_box(const std::array<double, 7>& b,
                                         const data::KittiCalib& calib, const ImageSize& image) {
  const double l = b[3], h = b[4], w = b[5], c = std::cos(b[6]), s = std::sin(b[6]);
  double x1 = INFINITY, y1 = INFINITY, x2 = -INFINITY, y2 = -INFINITY;
  for (int k = 0; k < 8; ++k) {
    const double u = (k & 1) ? 0.5 * l : -0.5 * l;
    const double v = (k & 2) ? 0.5 * w : -0.5 * w;
    const double up = (k & 4) ? -h : 0.0;  // camera y points down; y is the bottom
    const Eigen::Vector3d corner(b[0] + c * u + s * v, b[1] + up, b[2] - s * u + c * v);
    const Eigen::Vector2d uv = calib.rect_to_image(corner);
    x1 = std::min(x1, uv.x());
    y1 = std::min(y1, uv.y());
    x2 = std::max(x2, uv.x());
    y2 = std::max(y2, uv.y());
  }
  const double xmax = image.width - 1.0, ymax = image.height - 1.0;
  return {std::clamp(x1, 0.0, xmax), std::clamp(y1, 0.0, ymax), std::clamp(x2, 0.0, xmax),
          std::clamp(y2, 0.0, ymax)};
}

std::vector<data::KittiObject> predictions_to_kitti(const std::vector<LidarPrediction>& predictions,
                                                    const data::KittiCalib& calib,
                                                    const ImageSize& image,
                                                    const ExportOptions& options) {
  TORCH_CHECK(image.width > 0 && image.height > 0,
              "predictions_to_kitti: image size must be positive, got ", image.width, "x",
              image.height);
  std::vector<data::KittiObject> out;
  out.reserve(predictions.size());
  for (const auto& p : predictions) {
    std::array<double, 7> box = p.box;
    for (int k = 0; k < 3; ++k) box[k] -= options.shift_coor[k];
    if (options.fov_filter &&
        !in_camera_view({box[0], box[1], box[2]}, calib, image, options.fov_margin_px))
      continue;
    const auto cam = data::lidar_box_to_camera(box, calib);
    data::KittiObject o;
    o.type = p.name;
    o.truncated = -1;
    o.occluded = -1;
    o.set_camera_box(cam);
    // OpenPCDet's alpha: the ray angle from the LiDAR origin, not the camera's.
    o.alpha = -std::atan2(-box[1], box[0]) + o.ry;
    o.bbox = project_camera_box(cam, calib, image);
    o.score = p.score;
    o.has_score = true;
    out.push_back(o);
  }
  return out;
}

std::string format_kitti_result_line(const data::KittiObject& o) {
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "%s %.2f %d %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f",
                o.type.c_str(), o.truncated, o.occluded, o.alpha, o.bbox[0], o.bbox[1], o.bbox[2],
                o.bbox[3], o.h, o.w, o.l, o.x, o.y, o.z, o.ry, o.score);
  return buf;
}

void write_kitti_result_file(const std::string& path,
                             const std::vector<data::KittiObject>& objects) {
  std::string text;
  for (const auto& o : objects) text += format_kitti_result_line(o) + "\n";
  write_file_atomic(path, text);
}

}  // namespace stal3d::eval
