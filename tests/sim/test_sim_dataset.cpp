// The written dataset: byte-identical for a seed whatever the thread count, resumable, and
// readable through the KITTI readers with the simulated boxes intact.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "sim_support.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/sim/dataset_stats.h"
#include "stal3d/sim/kitti_writer.h"
#include "stal3d/sim/simulator.h"
#include "support.h"

namespace stal3d::test {
namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

sim::SimulateOptions options(const std::string& dir, int threads) {
  sim::SimulateOptions o;
  o.frames = 3;
  o.out_dir = dir;
  o.seed = 42;
  o.rain_random = true;
  o.threads = threads;
  return o;
}

TEST(SimDataset, DeterministicAcrossThreadCountsAndResumable) {
  const sim::DomainConfig c = preset("nuscenes_like");
  const std::string a = fresh_dir("det_a"), b = fresh_dir("det_b");
  const auto sa = sim::simulate_dataset(c, options(a, 1));
  const auto sb = sim::simulate_dataset(c, options(b, 2));
  EXPECT_EQ(sa.written, 3);
  EXPECT_EQ(sb.written, 3);
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(a)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), a);
    ASSERT_TRUE(fs::exists(fs::path(b) / rel)) << rel;
    EXPECT_EQ(slurp(e.path()), slurp(fs::path(b) / rel)) << rel;
    ++files;
  }
  EXPECT_EQ(files, 3 * 3 + 2 + 2);  // frames x (bin, label, calib) + ImageSets + meta + weather

  const std::string weather = slurp(fs::path(a) / "frame_weather.txt");
  EXPECT_NE(weather.find("000002 "), std::string::npos);
  EXPECT_EQ(sim::simulate_frame(c, 42, 2, -1).rain_rate, sim::random_rain_rate(42, 2));

  // A rerun skips complete frames; a frame missing one file is simulated again, identically.
  const std::string label = a + "/training/label_2/000001.txt";
  const std::string before = slurp(label);
  fs::remove(label);
  const auto again = sim::simulate_dataset(c, options(a, 2));
  EXPECT_EQ(again.skipped, 2);
  EXPECT_EQ(again.written, 1);
  EXPECT_EQ(slurp(label), before);

  // Another seed into the same folder is refused.
  auto other = options(a, 1);
  other.seed = 43;
  STAL3D_EXPECT_THROWS_WITH(sim::simulate_dataset(c, other), "use another --out");
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(SimDataset, ReadsBackThroughKittiReaders) {
  const sim::DomainConfig c = preset("kitti_like");
  const std::string dir = fresh_dir("readback");
  auto o = options(dir, 2);
  o.rain_random = false;
  o.frames = 2;
  sim::simulate_dataset(c, o);
  const std::string train = slurp(dir + "/ImageSets/train.txt"), val = slurp(dir + "/ImageSets/val.txt");
  EXPECT_EQ(std::count(train.begin(), train.end(), '\n') + std::count(val.begin(), val.end(), '\n'), 2);
  int labels = 0;
  for (int i = 0; i < 2; ++i) {
    const sim::SimFrame f = sim::simulate_frame(c, o.seed, i, 0);
    const std::string id = sim::frame_id(i), root = dir + "/training/";
    const at::Tensor pts = io::load_points_bin(root + "velodyne/" + id + ".bin", 4);
    ASSERT_EQ(pts.size(0), static_cast<int64_t>(f.points.size()));
    EXPECT_EQ(pts[0][0].item<float>(), f.points.xyzi[0]);
    const auto calib = data::load_kitti_calib(root + "calib/" + id + ".txt");
    const auto objects = data::load_kitti_objects(root + "label_2/" + id + ".txt");
    ASSERT_EQ(objects.size(), f.labels.size());
    for (size_t k = 0; k < objects.size(); ++k) {
      const auto& want = f.scene.objects[f.label_scene_index[k]];
      EXPECT_EQ(objects[k].type, want.cls);
      const auto got = data::camera_box_to_lidar(objects[k].camera_box(), calib);
      for (int d = 0; d < 6; ++d) EXPECT_NEAR(got[d], want.box[d], 1e-4) << "field " << d;
      EXPECT_NEAR(std::remainder(got[6] - want.box[6], 2 * M_PI), 0, 1e-4);
      EXPECT_GE(objects[k].occluded, 0);
      EXPECT_LE(objects[k].occluded, 2);
      EXPECT_GE(objects[k].truncated, 0);
      EXPECT_LE(objects[k].truncated, 1);
      // Front-camera labels: the 2-D box lies in the image.
      EXPECT_GE(objects[k].bbox[0], 0);
      EXPECT_LE(objects[k].bbox[2], c.image_width - 1);
      EXPECT_LT(objects[k].bbox[0], objects[k].bbox[2]);
      ++labels;
    }
  }
  EXPECT_GT(labels, 0);
  fs::remove_all(dir);
}

// A frame listed by its point file but missing its label or calib is an error naming the file
// (it used to be left out silently, and the statistics covered fewer frames than the folder holds).
TEST(DatasetStats, AFrameWithoutItsCalibOrLabelIsAnErrorNamingTheFile) {
  namespace fs = std::filesystem;
  const fs::path root = fs::temp_directory_path() / ("stal3d_stats_missing_" + std::to_string(::getpid()));
  fs::remove_all(root);
  for (const char* sub : {"velodyne", "label_2", "calib"}) fs::create_directories(root / "training" / sub);
  const float point[4] = {10, 0, -1, 0.5};
  std::ofstream(root / "training/velodyne/000000.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(point), sizeof(point));
  std::ofstream(root / "training/label_2/000000.txt") << "";
  STAL3D_EXPECT_THROWS_WITH(sim::compute_dataset_stats(root.string()), "calib/000000.txt is missing (frame 000000");
  fs::remove(root / "training/label_2/000000.txt");
  STAL3D_EXPECT_THROWS_WITH(sim::compute_dataset_stats(root.string()), "label_2/000000.txt is missing");
  fs::remove_all(root);
}

}  // namespace stal3d::test
