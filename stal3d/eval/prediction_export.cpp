#include "stal3d/eval/prediction_export.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "stal3d/common/atomic_file.h"

namespace stal3d::eval {

std::vector<data::KittiObject> predictions_to_kitti(const std::vector<LidarPrediction>& predictions,
                                                    const data::KittiCalib& calib,
                                                    const data::ImageSize& image,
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
        !data::in_camera_view({box[0], box[1], box[2]}, calib, image, options.fov_margin_px))
      continue;
    const auto cam = data::lidar_box_to_camera(box, calib);
    data::KittiObject o;
    o.type = p.name;
    o.truncated = -1;
    o.occluded = -1;
    o.set_camera_box(cam);
    // OpenPCDet's alpha: the ray angle from the LiDAR origin, not the camera's.
    o.alpha = -std::atan2(-box[1], box[0]) + o.ry;
    o.bbox = data::project_camera_box(cam, calib, image);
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
