#pragma once
// What a camera of a KITTI calibration sees: whether a LiDAR point lies in its image, and the 2-D
// box of a camera-frame 3-D box. The dataset readers, the simulator's labels and the prediction
// export share them.

#include <array>

#include "stal3d/data/kitti_calib.h"

namespace stal3d::data {

struct ImageSize {
  int width = 1242;
  int height = 375;
};

// Whether a LiDAR point projects into the image widened by `margin` pixels with depth >= 0.
bool in_camera_view(const std::array<double, 3>& lidar_point, const KittiCalib& calib,
                    const ImageSize& image, double margin);

// min/max of the projected 8 corners of a camera box (x, y, z bottom centre, l, h, w, ry),
// clipped to [0, width - 1] x [0, height - 1].
std::array<double, 4> project_camera_box(const std::array<double, 7>& camera_box,
                                         const KittiCalib& calib, const ImageSize& image);

}  // namespace stal3d::data
