#include "stal3d/sim/labels.h"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>

#include "stal3d/data/camera_view.h"

namespace stal3d::sim {

data::KittiCalib synthetic_calib(const DomainConfig& config) {
  data::KittiCalib c;
  const double w = config.image_width, h = config.image_height;
  // Focal length of the KITTI P2; principal point at the image centre.
  c.P2 << 721.5377, 0, w / 2, 0, 0, 721.5377, h / 2, 0, 0, 0, 1, 0;
  c.R0_rect.setIdentity();
  const double sensor_z = config.sensor.ground_z + config.sensor.mount_height;
  const Eigen::Vector3d cam_in_lidar(0.27, 0, sensor_z - 0.08);
  Eigen::Matrix3d R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;  // LiDAR (x fwd, y left, z up) -> camera (x right, y down, z fwd)
  c.Tr_velo_to_cam.leftCols<3>() = R;
  c.Tr_velo_to_cam.col(3) = -R * cam_in_lidar;
  return c;
}

int occlusion_level(int expected, int visible) {
  if (expected <= 0) return 2;
  const double blocked = 1.0 - double(visible) / expected;
  return blocked < 0.1 ? 0 : blocked < 0.5 ? 1 : 2;
}

double truncation(const std::array<double, 7>& b, const data::KittiCalib& calib, int width, int height) {
  const double c = std::cos(b[6]), s = std::sin(b[6]);
  int outside = 0, total = 0;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) {
        const double lx = (i / 4.0 - 0.5) * b[3], ly = (j / 4.0 - 0.5) * b[4], lz = (k / 4.0 - 0.5) * b[5];
        const Eigen::Vector3d p(b[0] + c * lx - s * ly, b[1] + s * lx + c * ly, b[2] + lz);
        double depth = 0;
        const Eigen::Vector2d uv = calib.rect_to_image(calib.lidar_to_rect(p), &depth);
        ++total;
        if (depth <= 0.1 || uv.x() < 0 || uv.x() > width - 1 || uv.y() < 0 || uv.y() > height - 1) ++outside;
      }
  return double(outside) / total;
}

data::KittiObject label_object(const std::array<double, 7>& b, const std::string& cls, int occluded,
                               const data::KittiCalib& calib, const data::ImageSize& image) {
  data::KittiObject o;
  o.type = cls;
  auto cam = data::lidar_box_to_camera(b, calib);
  cam[6] = wrap_angle(cam[6]);
  o.set_camera_box(cam);
  o.occluded = occluded;
  // Alpha: the observation angle, ry minus the viewing direction (OpenPCDet's formula).
  o.alpha = wrap_angle(-std::atan2(-b[1], b[0]) + o.ry);
  if (data::in_camera_view({b[0], b[1], b[2]}, calib, image, 0.0)) {
    o.truncated = truncation(b, calib, image.width, image.height);
    o.bbox = data::project_camera_box(cam, calib, image);
  } else {
    // Behind or beside the camera (360-degree domains): no image box.
    o.truncated = 1.0;
    o.bbox = {0, 0, 0, 0};
  }
  return o;
}

FrameLabels make_labels(const DomainConfig& config, const Scene& scene, const CastResult& cast,
                        const data::KittiCalib& calib) {
  FrameLabels out;
  const data::ImageSize image{config.image_width, config.image_height};
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& obj = scene.objects[i];
    const auto& b = obj.box;
    if (std::hypot(b[0], b[1]) > config.label_range) continue;
    if (config.label_fov == LabelFov::FrontCamera && !data::in_camera_view({b[0], b[1], b[2]}, calib, image, 0.0))
      continue;
    out.objects.push_back(
        label_object(b, obj.cls, occlusion_level(cast.expected_rays[i], cast.visible_rays[i]), calib, image));
    out.scene_index.push_back(static_cast<int>(i));
  }
  return out;
}

}  // namespace stal3d::sim
