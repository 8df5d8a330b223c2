#pragma once
// KITTI labels of a simulated frame: the synthetic camera calibration, which objects get a label
// (front camera view or 360 degrees, within the label range), truncation from the part of the box
// outside the image, occlusion level from the fraction of the object's rays that hit something
// else first, and the 2-D box of the projected corners.

#include <array>
#include <string>
#include <vector>

#include "stal3d/data/camera_view.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/ray_caster.h"
#include "stal3d/sim/scene.h"

namespace stal3d::sim {

// A KITTI-like camera (P2 of the object benchmark, identity R0_rect) looking along +x, mounted
// 0.27 m ahead of and 0.08 m below the LiDAR as on the KITTI car.
data::KittiCalib synthetic_calib(const DomainConfig& config);

// KITTI occlusion level from the fraction of the object's rays blocked by something else:
// < 10 % -> 0 (fully visible), < 50 % -> 1 (partly), else 2 (largely occluded; also no rays).
int occlusion_level(int expected_rays, int visible_rays);

// Fraction of the box (sampled on a 5x5x5 grid) that lies outside the image or behind the camera.
double truncation(const std::array<double, 7>& lidar_box, const data::KittiCalib& calib,
                  int image_width, int image_height);

// The KITTI label of one box in the LiDAR frame: camera box, alpha, and within the camera's view
// the truncation and the 2-D box of the projected corners (elsewhere truncation 1, no image box).
data::KittiObject label_object(const std::array<double, 7>& lidar_box, const std::string& cls, int occluded,
                               const data::KittiCalib& calib, const data::ImageSize& image);

struct FrameLabels {
  std::vector<data::KittiObject> objects;
  std::vector<int> scene_index;  // object index in the Scene of each label
};

FrameLabels make_labels(const DomainConfig& config, const Scene& scene, const CastResult& cast,
                        const data::KittiCalib& calib);

}  // namespace stal3d::sim
