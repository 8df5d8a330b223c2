#include "stal3d/data/kitti_calib.h"

#include <c10/util/Exception.h>

#include <Eigen/LU>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

namespace stal3d::data {
namespace {

constexpr double kPi = 3.14159265358979323846;

}  // namespace

Eigen::Vector3d KittiCalib::lidar_to_rect(const Eigen::Vector3d& p) const {
  return R0_rect * (Tr_velo_to_cam.leftCols<3>() * p + Tr_velo_to_cam.col(3));
}

Eigen::Vector3d KittiCalib::rect_to_lidar(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d cam = R0_rect.inverse() * p;
  return Tr_velo_to_cam.leftCols<3>().inverse() * (cam - Tr_velo_to_cam.col(3));
}

Eigen::Vector2d KittiCalib::rect_to_image(const Eigen::Vector3d& p, double* depth) const {
  const Eigen::Vector3d h = P2.leftCols<3>() * p + P2.col(3);
  if (depth) *depth = h.z() - P2(2, 3);
  return {h.x() / h.z(), h.y() / h.z()};
}

KittiCalib load_kitti_calib(const std::string& path) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "cannot open KITTI calib file '", path, "'");
  std::map<std::string, std::vector<double>> values;
  std::map<std::string, int> line_of;
  std::string line;
  for (int line_no = 1; std::getline(in, line); ++line_no) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto colon = line.find(':');
    TORCH_CHECK(colon != std::string::npos, path, ":", line_no, ": expected 'KEY: values', got '",
                line, "'");
    const std::string key = line.substr(0, colon);
    std::istringstream fields(line.substr(colon + 1));
    std::vector<double> v;
    std::string token;
    while (fields >> token) {
      char* end = nullptr;
      const double d = std::strtod(token.c_str(), &end);
      TORCH_CHECK(end != token.c_str() && *end == '\0' && std::isfinite(d), path, ":", line_no,
                  ": value '", token, "' of ", key, " is not a finite number");
      v.push_back(d);
    }
    values[key] = v;
    line_of[key] = line_no;
  }
  auto take = [&](const char* key, size_t count) -> const std::vector<double>& {
    auto it = values.find(key);
    TORCH_CHECK(it != values.end(), path, ": missing calibration key '", key, "'");
    TORCH_CHECK(it->second.size() == count, path, ":", line_of[key], ": ", key, " must have ",
                count, " values, got ", it->second.size());
    return it->second;
  };
  KittiCalib calib;
  const auto& p2 = take("P2", 12);
  const auto& r0 = take("R0_rect", 9);
  const auto& tr = take("Tr_velo_to_cam", 12);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) {
      calib.P2(r, c) = p2[r * 4 + c];
      calib.Tr_velo_to_cam(r, c) = tr[r * 4 + c];
    }
    for (int c = 0; c < 3; ++c) calib.R0_rect(r, c) = r0[r * 3 + c];
  }
  return calib;
}

std::array<double, 7> camera_box_to_lidar(const std::array<double, 7>& cam, const KittiCalib& calib) {
  const Eigen::Vector3d bottom = calib.rect_to_lidar({cam[0], cam[1], cam[2]});
  const double l = cam[3], h = cam[4], w = cam[5], ry = cam[6];
  return {bottom.x(), bottom.y(), bottom.z() + h / 2, l, w, h, -(ry + kPi / 2)};
}

std::array<double, 7> lidar_box_to_camera(const std::array<double, 7>& box, const KittiCalib& calib) {
  const Eigen::Vector3d bottom = calib.lidar_to_rect({box[0], box[1], box[2] - box[5] / 2});
  return {bottom.x(), bottom.y(), bottom.z(), box[3], box[5], box[4], -box[6] - kPi / 2};
}

}  // namespace stal3d::data
