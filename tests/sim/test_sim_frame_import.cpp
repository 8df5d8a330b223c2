// Real frames of other layouts imported as KITTI frames (issue 24: a real test set beyond the
// three KITTI frames): the rays that see or are hidden from a box against hand-placed points and a
// ray-marching reference, and a constructed sweep imported ahead and behind, read back with the
// KITTI readers and compared with its boxes moved and turned by hand.

#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "sim_support.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/sim/dataset_stats.h"
#include "stal3d/sim/frame_import.h"
#include "stal3d/sim/labels.h"

namespace stal3d::test {
namespace {

constexpr double kPi = 3.14159265358979323846;

at::Tensor points_of(const std::vector<double>& xyz) {
  return at::tensor(xyz, at::kDouble).reshape({static_cast<int64_t>(xyz.size() / 3), 3});
}

TEST(SimFrameImport, RaysInsideABoxSeeItAndPointsInFrontOfItHideIt) {
  const std::array<double, 7> box{10, 0, 0, 4, 2, 2, 0};  // x 8..12, y -1..1, z -1..1
  // Inside; in front on the same ray; in front but as low as the ground; beyond it (the ray went
  // through); beside it (the ray misses it); behind the sensor.
  const sim::BoxRays r = sim::box_rays(box, points_of({10, 0.5, 0.2, 5, 0, 0, 5, 0, -0.85, 20, 0, 0, 5, 5, 0, -5, 0, 0}));
  EXPECT_EQ(r.visible, 1);
  EXPECT_EQ(r.blocked, 1);
  // The same box turned by 90 degrees and moved to the left: its length now lies along y.
  const std::array<double, 7> turned{0, 10, 0, 4, 2, 2, kPi / 2};
  const sim::BoxRays t = sim::box_rays(turned, points_of({0, 11.7, 0, 0.8, 10, 0.5, 0, 4, 0.1, 1.5, 10, 0}));
  EXPECT_EQ(t.visible, 2);  // 1.7 along its length, 0.8 across its width
  EXPECT_EQ(t.blocked, 1);  // (1.5, 10) is beside it: 1.5 > its half width 1
}

// Brute force: march from each point away from the sensor, 5 mm at a time, and ask whether the ray
// enters the box.
TEST(SimFrameImport, RayCountsMatchAMarchingReference) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const std::array<double, 7> b{9 + 5 * u(rng), 6 * u(rng), 0.3 * u(rng), 3 + u(rng), 1.8 + 0.3 * u(rng),
                                  1.5 + 0.2 * u(rng), kPi * u(rng)};
    std::vector<double> xyz;
    for (int i = 0; i < 400; ++i) {
      const double s = 0.2 + 0.9 * (u(rng) + 1);  // from 0.2 to 2 times the way to the box's centre
      xyz.insert(xyz.end(), {s * b[0] + 2 * u(rng), s * b[1] + 2 * u(rng), b[2] + 1.2 * u(rng)});
    }
    const double c = std::cos(b[6]), sn = std::sin(b[6]);
    auto inside = [&](double x, double y, double z) {
      const double lx = c * (x - b[0]) + sn * (y - b[1]), ly = -sn * (x - b[0]) + c * (y - b[1]);
      return std::abs(lx) <= b[3] / 2 && std::abs(ly) <= b[4] / 2 && std::abs(z - b[2]) <= b[5] / 2;
    };
    int visible = 0, blocked = 0;
    for (size_t i = 0; i < xyz.size(); i += 3) {
      if (inside(xyz[i], xyz[i + 1], xyz[i + 2])) {
        ++visible;
        continue;
      }
      if (xyz[i + 2] < b[2] - b[5] / 2 + 0.3) continue;
      const double r = std::sqrt(xyz[i] * xyz[i] + xyz[i + 1] * xyz[i + 1] + xyz[i + 2] * xyz[i + 2]);
      for (double d = r; d < 40; d += 0.005)
        if (inside(d / r * xyz[i], d / r * xyz[i + 1], d / r * xyz[i + 2])) {
          ++blocked;
          break;
        }
    }
    const sim::BoxRays r = sim::box_rays(b, points_of(xyz));
    EXPECT_EQ(r.visible, visible) << "trial " << trial;
    // The march steps over corners thinner than its step; the slabs do not.
    EXPECT_NEAR(r.blocked, blocked, 1) << "trial " << trial;
    EXPECT_GT(visible + blocked, 0);
  }
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

// A sweep in a frame whose origin is not the sensor's: a car ahead fully seen, a car behind hidden
// by a wall between it and the sensor, a bus beside.
struct ForeignSweep {
  std::string points, labels;
  std::array<double, 3> origin{1.35, 0, 1.64};
};

ForeignSweep write_sweep(const std::string& dir) {
  ForeignSweep s;
  std::vector<float> p;
  auto add = [&](double x, double y, double z, double i) {
    p.insert(p.end(), {float(x + s.origin[0]), float(y + s.origin[1]), float(z + s.origin[2]), float(i)});
  };
  // The car ahead, centre (12, 0, -1.2) in the sensor's frame: returns just inside its rear.
  for (int a = 0; a < 10; ++a)
    for (int k = 0; k < 6; ++k) add(10.4, -0.8 + 0.16 * a, -1.9 + 0.2 * k, 200);
  // Behind: a wall at x -6 before the car at x -15, and three returns on the car over its top.
  for (int a = 0; a < 10; ++a)
    for (int k = 0; k < 6; ++k) add(-6, -0.4 + 0.09 * a, -0.7 + 0.07 * k, 50);
  for (int a = 0; a < 3; ++a) add(-14, -0.5 + 0.5 * a, -0.6, 90);
  for (int k = 0; k < 30; ++k) add(3 + k, 6, -1.99, 20);  // the ground
  s.points = dir + "/sweep.bin";
  std::ofstream(s.points, std::ios::binary).write(reinterpret_cast<const char*>(p.data()),
                                                  static_cast<std::streamsize>(p.size() * sizeof(float)));
  s.labels = dir + "/sweep.txt";
  auto line = [&](const char* cls, double x, double y, double z, double l, double w, double h, double yaw) {
    return std::string(cls) + " " + std::to_string(x + s.origin[0]) + " " + std::to_string(y + s.origin[1]) + " " +
           std::to_string(z + s.origin[2]) + " " + std::to_string(l) + " " + std::to_string(w) + " " +
           std::to_string(h) + " " + std::to_string(yaw) + " 0 uuid\n";
  };
  write_text(s.labels, "# category x y z dx dy dz yaw num_interior_pts track_uuid\n" +
                           line("REGULAR_VEHICLE", 12, 0, -1.2, 4, 1.8, 1.6, 0.1) +
                           line("REGULAR_VEHICLE", -15, 0, -1.2, 4.4, 1.9, 1.5, 3.0) +
                           line("BUS", 8, 12, -0.4, 11, 2.6, 3.2, 1.5));
  return s;
}

std::array<double, 7> turned(const std::array<double, 7>& b, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * b[0] - s * b[1], s * b[0] + c * b[1], b[2], b[3], b[4], b[5], b[6] + yaw};
}

double angle_gap(double a, double b) { return std::abs(std::remainder(a - b, 2 * kPi)); }

TEST(SimFrameImport, ASweepSeenAheadAndBehindReadsBackAsKittiFrames) {
  namespace fs = std::filesystem;
  const std::string dir = fresh_dir("frame_import");
  const ForeignSweep s = write_sweep(dir);
  sim::LidarFrameLayout layout;
  layout.sensor_origin = s.origin;
  layout.intensity_scale = 1.0 / 255;
  const sim::DomainConfig camera = preset("argoverse2_like_urban");
  const data::KittiCalib calib = sim::synthetic_calib(camera);
  const std::string root = dir + "/kitti";
  const std::vector<std::string> ids = sim::import_lidar_frames(
      {sim::LidarFrameFiles(s.points, s.labels)}, layout, {0, 180}, calib, {camera.image_width, camera.image_height}, root);
  ASSERT_EQ(ids, (std::vector<std::string>{"000000", "000001"}));
  std::ifstream sources(root + "/sources.txt");
  std::string id, file;
  double view = -1;
  sources >> id >> file >> view;
  EXPECT_EQ(id, "000000");
  EXPECT_EQ(file, s.points);
  EXPECT_EQ(view, 0);
  sources >> id >> file >> view;
  EXPECT_EQ(view, 180);
  std::ifstream val(root + "/ImageSets/val.txt");
  std::string a, b;
  val >> a >> b;
  EXPECT_EQ(a + b, "000000000001");

  const std::array<double, 7> ahead{12, 0, -1.2, 4, 1.8, 1.6, 0.1}, behind{-15, 0, -1.2, 4.4, 1.9, 1.5, 3.0};
  for (int v = 0; v < 2; ++v) {
    const std::string t = root + "/training/";
    const data::KittiCalib c = data::load_kitti_calib(t + "calib/" + ids[v] + ".txt");
    const std::vector<data::KittiObject> labels = data::load_kitti_objects(t + "label_2/" + ids[v] + ".txt");
    ASSERT_EQ(labels.size(), 3u);
    EXPECT_EQ(labels[0].type, "Car");
    EXPECT_EQ(labels[1].type, "Car");
    EXPECT_EQ(labels[2].type, "BUS");  // no KITTI class of that meaning: kept as it is
    const double yaw = v == 0 ? 0 : -kPi;
    for (int k = 0; k < 2; ++k) {
      const std::array<double, 7> want = turned(k == 0 ? ahead : behind, yaw);
      const std::array<double, 7> got = data::camera_box_to_lidar(labels[k].camera_box(), c);
      for (int j = 0; j < 6; ++j) EXPECT_NEAR(got[j], want[j], 1e-4) << "view " << v << " box " << k << " field " << j;
      EXPECT_LT(angle_gap(got[6], want[6]), 1e-4);
    }
    // The car in front of the camera has an image box and no truncation; the one behind it none.
    const data::KittiObject& front = labels[v == 0 ? 0 : 1];
    const data::KittiObject& back = labels[v == 0 ? 1 : 0];
    EXPECT_GT(front.bbox[3] - front.bbox[1], 25) << "view " << v;
    EXPECT_EQ(front.truncated, 0);
    EXPECT_EQ(back.truncated, 1);
    EXPECT_EQ(back.bbox[3] - back.bbox[1], 0);
    // Occlusion from the sweep's own points: seen whole ahead, hidden behind the wall.
    EXPECT_EQ(labels[0].occluded, 0);
    EXPECT_EQ(labels[1].occluded, 2);

    const at::Tensor pts = io::load_points_bin(t + "velodyne/" + ids[v] + ".bin", 4);
    ASSERT_EQ(pts.size(0), 60 + 60 + 3 + 30);
    // The first point, on the car ahead, moved to the sensor's origin and turned with the view.
    const double sign = v == 0 ? 1 : -1;
    EXPECT_NEAR(pts[0][0].item<double>(), sign * 10.4, 1e-5);
    EXPECT_NEAR(pts[0][1].item<double>(), sign * -0.8, 1e-5);
    EXPECT_NEAR(pts[0][2].item<double>(), -1.9, 1e-5);
    EXPECT_NEAR(pts[0][3].item<double>(), 200.0 / 255, 1e-6);
  }

  // The statistics of the imported frame ahead are those of the sweep read in its own layout.
  const sim::DatasetStats direct = sim::compute_frame_stats("sweep", {sim::LidarFrameFiles(s.points, s.labels)}, layout);
  fs::remove(root + "/training/velodyne/000001.bin");  // keep the frame ahead only
  const sim::DatasetStats imported = sim::compute_dataset_stats(root);
  ASSERT_EQ(imported.frames, 1);
  EXPECT_EQ(imported.points_per_frame.mean(), direct.points_per_frame.mean());
  ASSERT_TRUE(imported.classes.count("Car"));
  for (const char* cls : {"Car", "BUS"})
    for (size_t k = 0; k < direct.classes.at(cls).points_by_distance.size(); ++k)
      EXPECT_EQ(imported.classes.at(cls).points_by_distance[k].sum, direct.classes.at(cls).points_by_distance[k].sum)
          << cls << " bin " << k;
}

TEST(SimFrameImport, BadViewsAreRefusedByName) {
  const std::string dir = fresh_dir("frame_import_bad");
  const ForeignSweep s = write_sweep(dir);
  sim::LidarFrameLayout layout;
  const sim::DomainConfig camera = preset("kitti_like");
  const data::KittiCalib calib = sim::synthetic_calib(camera);
  EXPECT_THROW(
      {
        try {
          sim::import_lidar_frames({sim::LidarFrameFiles(s.points, s.labels)}, layout, {0, 400}, calib, {}, dir + "/k");
        } catch (const c10::Error& e) {
          EXPECT_NE(std::string(e.what()).find("--views holds 400"), std::string::npos) << e.what();
          throw;
        }
      },
      c10::Error);
  EXPECT_THROW(sim::import_lidar_frames({sim::LidarFrameFiles(s.points, dir + "/missing.txt")}, layout, {0}, calib, {},
                                        dir + "/k"),
               c10::Error);
}

}  // namespace
}  // namespace stal3d::test
