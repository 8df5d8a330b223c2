#pragma once
// The three overlap criteria of the KITTI protocol for one frame: image-box IoU,
// rotated bird's-eye-view IoU and 3-D IoU, the latter two from stal3d::ops on the camera boxes.

#include <array>
#include <vector>

#include "stal3d/data/kitti_label.h"

namespace stal3d::eval {

// Axis-aligned image-box overlap of a and b: criterion -1 = intersection over union,
// 0 = intersection over a's area (how DontCare regions absorb detections).
double image_box_overlap(const std::array<double, 4>& a, const std::array<double, 4>& b,
                         int criterion = -1);

// A camera box (bottom centre x, y, z; l, h, w; ry) as the [x, y, z, dx, dy, dz, heading] box the
// ops take, in a frame whose ground plane is the camera's x-z plane and whose up axis is -y:
// (x, z, -y + h/2, l, w, h, -ry). Every corner lands where the reference puts it, so BEV and 3-D
// IoU are the reference's without a calibration.
std::array<double, 7> camera_box_to_ground_frame(const data::KittiObject& o);

// Overlap matrices of one frame, row-major [num_det x num_gt] (the reference's (dt, gt) order).
// BEV and 3-D entries of DontCare ground truths are 0 (they carry no 3-D box).
struct FrameOverlaps {
  int num_det = 0, num_gt = 0;
  std::vector<double> bbox, bev, box3d;
  double at(int metric, int det, int gt) const {
    const std::vector<double>& m = metric == 0 ? bbox : metric == 1 ? bev : box3d;
    return m[static_cast<size_t>(det) * num_gt + gt];
  }
};

FrameOverlaps compute_frame_overlaps(const std::vector<data::KittiObject>& gt,
                                     const std::vector<data::KittiObject>& det);

}  // namespace stal3d::eval
