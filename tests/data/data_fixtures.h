#pragma once
// Fixtures of the data-pipeline tests: scratch folders, a KITTI root over the real frames of
// ../shared/data/real/kitti_object (symlinked, with an ImageSets split), a synthetic frame with
// points in and around its boxes, and config builders.

#include <ATen/ATen.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "stal3d/data/dataset_config.h"
#include "stal3d/data/frame.h"
#include "support.h"

namespace stal3d::test {

// The scratch folders of this process, removed at exit.
struct ScratchDirs {
  std::vector<std::string> dirs;
  ~ScratchDirs() {
    std::error_code ec;
    for (const auto& d : dirs) std::filesystem::remove_all(d, ec);
  }
};
inline ScratchDirs scratch_dirs;

// A fresh folder under the temp directory (removed first); per process, so concurrent runs of the
// suite from other build folders do not collide.
inline std::string scratch_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("stal3d_data_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  scratch_dirs.dirs.push_back(dir.string());
  return dir.string();
}

inline void write_text(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream(path) << text;
}

inline void write_floats(const std::string& path, const std::vector<float>& v) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
}

// ROOT/training/{velodyne,label_2,calib} copied from the real frames (copies, so tests may break
// them), ROOT/ImageSets/train.txt = the given ids.
inline std::string real_kitti_root(const std::string& name, const std::vector<std::string>& ids = {"000000", "000001",
                                                                                                     "000002"}) {
  namespace fs = std::filesystem;
  const std::string root = scratch_dir(name);
  const fs::path src = real_data("kitti_object/training");
  std::string split;
  for (const auto& id : ids) {
    for (const auto& [sub, ext] : std::vector<std::pair<std::string, std::string>>{
             {"velodyne", ".bin"}, {"label_2", ".txt"}, {"calib", ".txt"}}) {
      fs::create_directories(fs::path(root) / "training" / sub);
      fs::copy_file(src / sub / (id + ext), fs::path(root) / "training" / sub / (id + ext));
    }
    split += id + "\n";
  }
  write_text(root + "/ImageSets/train.txt", split);
  return root;
}

inline data::DatasetConfig kitti_config(const std::string& root) {
  data::DatasetConfig c;
  c.name = "kitti_test";
  c.format = "kitti";
  c.root = root;
  c.class_names = {"Car", "Pedestrian", "Cyclist"};
  c.point_features = {"x", "y", "z", "intensity"};
  c.point_cloud_range = {-75.2, -75.2, -2, 75.2, 75.2, 4};
  c.min_points_in_gt = 0;
  return c;
}

// A frame with `m` well separated boxes on a ground plane, points on each box's surface and inside,
// plus background points; columns x, y, z, intensity.
inline data::Frame synthetic_frame(uint64_t seed, int64_t m = 4, int64_t points_per_box = 200,
                                   int64_t background = 2000) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  data::Frame f;
  f.id = "synthetic_" + std::to_string(seed);
  std::vector<float> boxes, pts;
  for (int64_t k = 0; k < m; ++k) {
    const double l = 3.5 + u(rng), w = 1.5 + 0.3 * u(rng), h = 1.4 + 0.3 * u(rng);
    const double x = 8.0 * k - 12 + u(rng), y = (k % 2 ? 4.0 : -4.0) + u(rng), heading = (u(rng) - 0.5) * 6.0;
    const double z = -1.6 + h / 2;
    boxes.insert(boxes.end(), {float(x), float(y), float(z), float(l), float(w), float(h), float(heading)});
    const double c = std::cos(heading), s = std::sin(heading);
    for (int64_t i = 0; i < points_per_box; ++i) {
      const double lx = (u(rng) - 0.5) * 0.98 * l, ly = (u(rng) - 0.5) * 0.98 * w, lz = (u(rng) - 0.5) * 0.98 * h;
      pts.insert(pts.end(), {float(x + lx * c - ly * s), float(y + lx * s + ly * c), float(z + lz), float(u(rng))});
    }
  }
  for (int64_t i = 0; i < background; ++i)
    pts.insert(pts.end(), {float((u(rng) - 0.5) * 60), float((u(rng) - 0.5) * 30), float(-1.6 + 2.5 * u(rng)),
                           float(u(rng))});
  f.points = at::tensor(pts, at::kFloat).view({-1, 4});
  f.gt_boxes = at::tensor(boxes, at::kFloat).view({m, 7});
  f.gt_classes = at::ones({m}, at::kLong);
  f.gt_scores = at::ones({m}, at::kFloat);
  return f;
}

}  // namespace stal3d::test
