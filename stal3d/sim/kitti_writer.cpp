#include "stal3d/sim/kitti_writer.h"

#include <cstdio>
#include <filesystem>

#include "stal3d/common/atomic_file.h"

namespace stal3d::sim {
namespace fs = std::filesystem;

std::string frame_id(int index) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%06d", index);
  return buf;
}

std::string format_label_line(const data::KittiObject& o) {
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "%s %.2f %d %.6f %.2f %.2f %.2f %.2f %.6f %.6f %.6f %.6f %.6f %.6f %.6f", o.type.c_str(),
                o.truncated, o.occluded, o.alpha, o.bbox[0], o.bbox[1], o.bbox[2], o.bbox[3], o.h, o.w,
                o.l, o.x, o.y, o.z, o.ry);
  return buf;
}

std::string format_calib(const data::KittiCalib& c) {
  auto row = [](const char* key, const double* v, int n) {
    std::string s = key;
    char buf[32];
    for (int i = 0; i < n; ++i) {
      std::snprintf(buf, sizeof(buf), " %.12e", v[i]);
      s += buf;
    }
    return s + "\n";
  };
  double p2[12], p0[12], r0[9], tr[12], imu[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 4; ++k) {
      p2[r * 4 + k] = c.P2(r, k);
      tr[r * 4 + k] = c.Tr_velo_to_cam(r, k);
      p0[r * 4 + k] = k == 3 ? 0.0 : c.P2(r, k);  // the reference camera: no baseline offset
    }
    for (int k = 0; k < 3; ++k) r0[r * 3 + k] = c.R0_rect(r, k);
  }
  return row("P0:", p0, 12) + row("P1:", p0, 12) + row("P2:", p2, 12) + row("P3:", p2, 12) +
         row("R0_rect:", r0, 9) + row("Tr_velo_to_cam:", tr, 12) + row("Tr_imu_to_velo:", imu, 12);
}

void write_frame(const std::string& root, const std::string& id, const std::vector<float>& xyzi,
                 const std::vector<data::KittiObject>& labels, const data::KittiCalib& calib) {
  const fs::path training = fs::path(root) / "training";
  for (const char* sub : {"velodyne", "label_2", "calib"}) fs::create_directories(training / sub);
  write_file_atomic((training / "velodyne" / (id + ".bin")).string(), xyzi.data(), xyzi.size() * sizeof(float));
  write_file_atomic((training / "calib" / (id + ".txt")).string(), format_calib(calib));
  std::string text;
  for (const auto& o : labels) text += format_label_line(o) + "\n";
  write_file_atomic((training / "label_2" / (id + ".txt")).string(), text);
}

bool frame_complete(const std::string& root, const std::string& id) {
  const fs::path training = fs::path(root) / "training";
  return fs::exists(training / "velodyne" / (id + ".bin")) && fs::exists(training / "calib" / (id + ".txt")) &&
         fs::exists(training / "label_2" / (id + ".txt"));
}

void write_image_sets(const std::string& root, const std::vector<std::string>& train,
                      const std::vector<std::string>& val) {
  const fs::path dir = fs::path(root) / "ImageSets";
  fs::create_directories(dir);
  auto join = [](const std::vector<std::string>& ids) {
    std::string s;
    for (const auto& id : ids) s += id + "\n";
    return s;
  };
  write_file_atomic((dir / "train.txt").string(), join(train));
  write_file_atomic((dir / "val.txt").string(), join(val));
}

}  // namespace stal3d::sim
