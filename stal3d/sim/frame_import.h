#pragma once
// Real frames of other layouts (lidar_frame.h) as a KITTI-layout dataset, so that the tools made
// for KITTI (infer --calib, eval with its difficulties, viz) run on them unchanged: a 360-degree
// sweep becomes one frame per view yaw (0 = ahead, 180 = behind), each seen by the synthetic
// camera of a domain preset (labels.h), with its labels' truncation, 2-D box and an occlusion
// level measured from the sweep's own points.

#include <ATen/core/Tensor.h>

#include <array>
#include <string>
#include <vector>

#include "stal3d/data/camera_view.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/sim/lidar_frame.h"

namespace stal3d::sim {

// The sweep's rays that meet a box: the points inside it (visible) and those that end nearer to
// the sensor (at the origin) than where their ray enters the box, above its lowest 0.3 m (blocked:
// the ground in front of an object does not hide it). Rays that pass through the box tell
// nothing and are not counted; firings without a return are not in the file.
struct BoxRays {
  int visible = 0;
  int blocked = 0;
};
BoxRays box_rays(const std::array<double, 7>& box, const at::Tensor& points);

// One frame in KITTI's terms: float32 x, y, z, intensity and a label per box, occlusion from
// box_rays (occlusion_level of visible + blocked rays), truncation and 2-D box from the camera.
struct KittiFrame {
  std::vector<float> xyzi;
  std::vector<data::KittiObject> labels;
};
KittiFrame kitti_frame_of(const LidarFrame& frame, const data::KittiCalib& calib, const data::ImageSize& image);

// Writes ROOT/training/{velodyne,label_2,calib}/<id>.txt|bin for every frame and view (ids 000000,
// 000001, ... frame by frame, views in the given order), ImageSets/train.txt and val.txt listing
// them all (these frames label a test set, not a split), and ROOT/sources.txt: "id points_file
// view_deg" per line. Returns the ids.
std::vector<std::string> import_lidar_frames(const std::vector<LidarFrameFiles>& frames,
                                             const LidarFrameLayout& layout, const std::vector<double>& views_deg,
                                             const data::KittiCalib& calib, const data::ImageSize& image,
                                             const std::string& root);

}  // namespace stal3d::sim
