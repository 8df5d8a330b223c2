#pragma once
// Detector output -> KITTI result files (as ST3D's generate_prediction_dicts): LiDAR-frame boxes, after undoing the
// dataset's SHIFT_COOR, become camera-frame KITTI lines with the 2-D box of the projected corners
// (clipped to the image) and alpha; optionally only boxes whose centre lies in the camera view.

#include <array>
#include <string>
#include <vector>

#include "stal3d/data/camera_view.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"

namespace stal3d::eval {

struct LidarPrediction {
  std::array<double, 7> box{};  // x, y, z (centre), dx, dy, dz, heading; in the shifted frame
  double score = 0;
  std::string name;  // evaluated class name, e.g. "Car"
};

struct ExportOptions {
  std::array<double, 3> shift_coor{0, 0, 0};  // what the dataset added to points and boxes
  bool fov_filter = false;                    // TEST.BOX_FILTER.FOV_FILTER
  double fov_margin_px = 5.0;
};

std::vector<data::KittiObject> predictions_to_kitti(const std::vector<LidarPrediction>& predictions,
                                                    const data::KittiCalib& calib,
                                                    const data::ImageSize& image,
                                                    const ExportOptions& options = {});

// One 16-field result line (no newline), 4 decimals as OpenPCDet writes them.
std::string format_kitti_result_line(const data::KittiObject& o);

// All lines of a frame's result file, written atomically (an empty file for no detections).
void write_kitti_result_file(const std::string& path,
                             const std::vector<data::KittiObject>& objects);

}  // namespace stal3d::eval
