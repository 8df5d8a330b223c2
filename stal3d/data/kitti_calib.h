#pragma once
// KITTI object calibration (calib/*.txt): camera projection P2, rectification R0_rect and the
// LiDAR-to-camera transform Tr_velo_to_cam, with OpenPCDet's point and box conversions (box_utils).

#include <Eigen/Core>

#include <array>
#include <string>

namespace stal3d::data {

struct KittiCalib {
  Eigen::Matrix<double, 3, 4> P2 = Eigen::Matrix<double, 3, 4>::Zero();
  Eigen::Matrix3d R0_rect = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 3, 4> Tr_velo_to_cam = Eigen::Matrix<double, 3, 4>::Zero();

  // LiDAR -> rectified camera, and back.
  Eigen::Vector3d lidar_to_rect(const Eigen::Vector3d& p) const;
  Eigen::Vector3d rect_to_lidar(const Eigen::Vector3d& p) const;
  // Rectified camera -> image pixel (u, v); `depth` receives the camera z.
  Eigen::Vector2d rect_to_image(const Eigen::Vector3d& p, double* depth = nullptr) const;
};

// Parses a KITTI calib file; errors name the file, the line and the key.
KittiCalib load_kitti_calib(const std::string& path);

// Box conversions. Camera box: (x, y, z) bottom centre in rect coordinates, (l, h, w), ry.
// LiDAR box: (x, y, z) centre, (dx, dy, dz) = (l, w, h), heading = -(ry + pi/2).
std::array<double, 7> camera_box_to_lidar(const std::array<double, 7>& cam_xyz_lhw_ry,
                                          const KittiCalib& calib);
std::array<double, 7> lidar_box_to_camera(const std::array<double, 7>& lidar_box,
                                          const KittiCalib& calib);

}  // namespace stal3d::data
