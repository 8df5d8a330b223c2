#pragma once
// KITTI object layout (real KITTI and the simulator's output):
//   ROOT/training/velodyne/<id>.bin   float32 x, y, z, intensity
//   ROOT/training/label_2/<id>.txt    camera-frame labels (converted to LiDAR boxes)
//   ROOT/training/calib/<id>.txt
//   ROOT/ImageSets/<split>.txt
// Boxes: bottom centre -> centre, (l, h, w, ry) -> (dx, dy, dz, heading). DontCare and untrained
// classes are not in Frame::gt_boxes but stay in annotations() for evaluation.

#include "stal3d/data/dataset.h"

namespace stal3d::data {

class KittiDataset : public Dataset {
 public:
  KittiDataset(const DatasetConfig& config, const std::string& split);
  Frame load(int64_t i) const override;
  bool has_labels() const override { return has_labels_; }
  data::FrameAnnotations annotations(int64_t i) const override;
  KittiCalib calib(int64_t i) const override;

  std::string velodyne_path(const std::string& id) const;
  std::string label_path(const std::string& id) const;
  std::string calib_path(const std::string& id) const;

 private:
  std::string training_;
  bool has_labels_ = false;
};

// [N] bool: points whose rectified projection lies inside the image (margin 0) with depth >= 0
// (KittiDataset.get_fov_flag).
at::Tensor kitti_fov_mask(const at::Tensor& points, const KittiCalib& calib, int64_t width, int64_t height);

}  // namespace stal3d::data
