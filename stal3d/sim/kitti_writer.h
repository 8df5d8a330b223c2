#pragma once
// Writes simulated frames in the KITTI object layout the real-data readers expect:
//   ROOT/training/velodyne/NNNNNN.bin  float32 x, y, z, intensity
//   ROOT/training/label_2/NNNNNN.txt   15-field KITTI labels
//   ROOT/training/calib/NNNNNN.txt     P0..P3, R0_rect, Tr_velo_to_cam, Tr_imu_to_velo
//   ROOT/ImageSets/{train,val}.txt
// Each file is written atomically, so a frame is complete exactly when all three files exist.

#include <string>
#include <vector>

#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"

namespace stal3d::sim {

std::string frame_id(int index);  // "000042"

// One label line without newline; geometry with 6 decimals so that camera <-> LiDAR round trips
// stay well inside 1e-4 (real KITTI labels carry 2).
std::string format_label_line(const data::KittiObject& o);
std::string format_calib(const data::KittiCalib& calib);

void write_frame(const std::string& root, const std::string& id, const std::vector<float>& xyzi,
                 const std::vector<data::KittiObject>& labels, const data::KittiCalib& calib);
bool frame_complete(const std::string& root, const std::string& id);

void write_image_sets(const std::string& root, const std::vector<std::string>& train,
                      const std::vector<std::string>& val);

}  // namespace stal3d::sim
