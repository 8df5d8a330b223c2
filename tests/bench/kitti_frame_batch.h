#pragma once
// The detector benchmarks' input: the real KITTI frame's wedge in front of the sensor (x > 0,
// |y| < x) voxelized for a model config, with the frame's Car / Pedestrian / Cyclist labels as
// ground truth (classes 1 / 2 / 3) and its points for point-based stages.

#include <ATen/ATen.h>

#include <string>
#include <vector>

#include "stal3d/config/model_config.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/modules/detectors/batch.h"
#include "stal3d/ops/ops.h"

namespace stal3d::bench {

// `frame`: training/velodyne/<id>.bin of a KITTI object folder (calib/ and label_2/ beside it).
inline at::Tensor kitti_wedge_points(const std::string& frame) {
  const at::Tensor points = io::load_points_bin(frame, 4);
  const at::Tensor x = points.select(1, 0), y = points.select(1, 1);
  return points.index({(x > 0) & (y.abs() < x)}).contiguous();
}

inline nn::Batch kitti_frame_batch(const std::string& frame, const config::ModelConfig& cfg) {
  const std::string root = frame.substr(0, frame.rfind("/velodyne/"));
  const std::string id = frame.substr(frame.rfind('/') + 1, 6);
  const at::Tensor wedge = kitti_wedge_points(frame).narrow(1, 0, cfg.model.point_features()).contiguous();
  auto [voxels, coords, num] = ops::voxelize(wedge, cfg.model.voxel_size(), cfg.model.point_cloud_range(), 5, 40000);
  nn::Batch batch;
  batch.voxels = voxels;
  batch.num_points = num;
  batch.coords = at::cat({at::zeros({coords.size(0), 1}, at::kInt), coords}, 1);
  batch.points = {wedge};
  const auto calib = data::load_kitti_calib(root + "/calib/" + id + ".txt");
  std::vector<double> flat;
  std::vector<int64_t> ids;
  for (const auto& o : data::load_kitti_objects(root + "/label_2/" + id + ".txt")) {
    const int64_t cls = o.type == "Car" ? 1 : o.type == "Pedestrian" ? 2 : o.type == "Cyclist" ? 3 : 0;
    if (cls == 0) continue;
    const auto b = data::camera_box_to_lidar(o.camera_box(), calib);
    flat.insert(flat.end(), b.begin(), b.end());
    ids.push_back(cls);
  }
  const int64_t m = static_cast<int64_t>(ids.size());
  batch.gt_boxes = at::tensor(flat, at::kDouble).reshape({1, m, 7}).to(at::kFloat);
  batch.gt_classes = at::tensor(ids, at::kLong).reshape({1, m});
  return batch;
}

}  // namespace stal3d::bench
