#include "stal3d/data/camera_view.h"

#include <algorithm>
#include <cmath>

namespace stal3d::data {

bool in_camera_view(const std::array<double, 3>& p, const KittiCalib& calib,
                    const ImageSize& image, double margin) {
  double depth = 0;
  const Eigen::Vector2d uv = calib.rect_to_image(calib.lidar_to_rect({p[0], p[1], p[2]}), &depth);
  return uv.x() >= -margin && uv.x() < image.width + margin && uv.y() >= -margin &&
         uv.y() < image.height + margin && depth >= 0;
}

std::array<double, 4> project_camera_box(const std::array<double, 7>& b,
                                         const KittiCalib& calib, const ImageSize& image) {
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

}  // namespace stal3d::data
