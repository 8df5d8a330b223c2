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

#include <nlohmann/json.hpp>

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

  // So is the same preset with other settings: its frames would be mixed with the old ones.
  sim::DomainConfig edited = preset("nuscenes_like");
  edited.settings_digest = "0badf00d";  // what an edit of its JSON does (SettingsDigest... below)
  ASSERT_NE(edited.settings_digest, c.settings_digest);
  STAL3D_EXPECT_THROWS_WITH(sim::simulate_dataset(edited, options(a, 1)), "the preset's settings changed since");
  // A folder written before the digest existed is checked on the rest.
  const fs::path meta = fs::path(a) / "sim_meta.json";
  const std::string with_digest = slurp(meta);
  nlohmann::json old = nlohmann::json::parse(with_digest);
  old.erase("settings_digest");
  std::ofstream(meta) << old.dump();
  EXPECT_EQ(sim::simulate_dataset(c, options(a, 1)).skipped, 3);
  std::ofstream(meta) << with_digest;
  // Asked to, a cache folder is simulated anew instead; another seed is still refused, and files the
  // simulator did not write stay.
  const std::string mine = a + "/notes.txt";
  std::ofstream(mine) << "kept";
  auto replace = options(a, 1);
  replace.frames = 2;
  replace.replace_changed = true;
  replace.seed = 43;
  STAL3D_EXPECT_THROWS_WITH(sim::simulate_dataset(edited, replace), "use another --out");
  replace.seed = 42;
  EXPECT_FALSE(sim::simulate_dataset(c, replace).replaced);  // the same settings: kept as they are
  const auto fresh = sim::simulate_dataset(edited, replace);
  EXPECT_TRUE(fresh.replaced);
  EXPECT_EQ(fresh.written, 2);
  EXPECT_EQ(fresh.skipped, 0);
  EXPECT_FALSE(fs::exists(a + "/training/velodyne/000002.bin"));  // the old third frame went with the rest
  EXPECT_TRUE(fs::exists(mine));
  EXPECT_NE(slurp(fs::path(a) / "sim_meta.json").find("0badf00d"), std::string::npos);
  EXPECT_FALSE(sim::simulate_dataset(edited, replace).replaced);
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(SimDataset, SettingsDigestIgnoresDocumentationKeys) {
  const std::string base = R"({"name": "d", %s "sensor": {"beam_blocks": [{"beams": 2, "top_deg": 0, "bottom_deg": %s}]},
      "classes": {"Car": {"per_frame": 1, "length": {"mean": 4, "std": 0}, "width": {"mean": 2, "std": 0},
                          "height": {"mean": 1.5, "std": 0}}}})";
  auto text = [&](const char* doc, const char* bottom) {
    std::string t = base;
    t.replace(t.find("%s"), 2, doc);
    t.replace(t.find("%s"), 2, bottom);
    return t;
  };
  const std::string plain = sim::parse_domain_config(text("", "-5"), "a.json").settings_digest;
  EXPECT_EQ(plain.size(), 8u);
  EXPECT_EQ(sim::parse_domain_config(text(R"("_about": "notes",)", "-5"), "b.json").settings_digest, plain);
  EXPECT_NE(sim::parse_domain_config(text("", "-6"), "c.json").settings_digest, plain);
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

// Frames of other layouts: a hand-made frame in the sensor frame (+x forward) and the same frame
// written the way nuScenes-like files hold it (the sensor 1.5 m up and 2 m back in the files'
// frame, turned by 90 degrees, intensity 0..255, a fifth column, class names of another dataset)
// give the same statistics; the counts inside the car's box are the hand-placed ones.
// Fuzzing findings (lidar_points_ring): intensities far outside [0, 1], or not finite, in a point
// file made the histograms convert an out-of-range float to int. They count in the end bins; a
// non-finite one is refused like a non-finite coordinate.
TEST(DatasetStats, AbsurdIntensitiesCountInTheEndBins) {
  const std::string dir = fresh_dir("absurd_intensity");
  const std::string points = dir + "/points.bin", labels = dir + "/labels.txt";
  const float xyzi[3][4] = {{10, 1, -1, 1e30f}, {12, -1, -1, -6.5e22f}, {14, 0, -1, 0.55f}};
  std::ofstream(points, std::ios::binary).write(reinterpret_cast<const char*>(xyzi), sizeof xyzi);
  std::ofstream(labels) << "# no boxes\n";
  const sim::DatasetStats s = sim::compute_frame_stats("absurd", {{points, labels}}, {});
  ASSERT_EQ(s.realism.points, 3);
  const auto share = s.realism.intensity_share(), fine = s.realism.intensity_share_fine();
  EXPECT_NEAR(share.front(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(share[5], 1.0 / 3, 1e-12);
  EXPECT_NEAR(share.back(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(fine.front(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(fine.back(), 1.0 / 3, 1e-12);
  // A non-finite intensity is no count at all: the file is refused, naming the point.
  const float nan_point[2][4] = {{10, 1, -1, 0.5f}, {12, -1, -1, std::nanf("")}};
  std::ofstream(points, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(nan_point), sizeof nan_point);
  STAL3D_EXPECT_THROWS_WITH(sim::compute_frame_stats("nan", {{points, labels}}, {}),
                            "points.bin': point 1 has a non-finite value");
  std::filesystem::remove_all(dir);
}

TEST(DatasetStats, OtherLayoutsAreMovedIntoTheSensorFrame) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("stal3d_stats_layout_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  // Sensor frame: ground points ahead, 12 points in a car 15 m ahead, a pedestrian's 3 points 8 m left.
  std::vector<std::array<float, 4>> pts;
  for (int k = 0; k < 200; ++k) pts.push_back({3.0f + 0.1f * k, 0.5f * (k % 7 - 3), -1.7f, 0.3f});
  for (int k = 0; k < 12; ++k) pts.push_back({14.0f + 0.15f * k, -0.5f + 0.08f * k, -1.0f, 0.6f});
  for (int k = 0; k < 3; ++k) pts.push_back({2.0f, 8.0f, -1.2f + 0.3f * k, 0.2f});
  const std::array<double, 7> car{15, 0, -0.95, 4.2, 1.8, 1.5, 0.1}, ped{2, 8, -0.9, 0.6, 0.6, 1.7, 0};
  const double yaw = -3.14159265358979323846 / 2, ox = -2, oy = 0, oz = 1.5;  // files' frame -> sensor frame
  auto write_frame = [&](const std::string& tag, bool foreign) {
    std::ofstream bin(dir / (tag + ".bin"), std::ios::binary);
    std::ofstream txt(dir / (tag + ".txt"));
    txt << "# class x y z dx dy dz yaw extra\n";
    // The inverse of the layout's move: rotate by -yaw, then add the origin.
    auto to_files = [&](double x, double y) {
      const double c = std::cos(-yaw), sn = std::sin(-yaw);
      return std::array<double, 2>{c * x - sn * y + ox, sn * x + c * y + oy};
    };
    for (const auto& p : pts) {
      std::vector<float> row;
      if (foreign) {
        const auto xy = to_files(p[0], p[1]);
        row = {static_cast<float>(xy[0]), static_cast<float>(xy[1]), static_cast<float>(p[2] + oz), p[3] * 255, 7};
      } else {
        row = {p[0], p[1], p[2], p[3]};
      }
      bin.write(reinterpret_cast<const char*>(row.data()), static_cast<std::streamsize>(row.size() * sizeof(float)));
    }
    for (const auto& [name, b] : {std::pair{std::string(foreign ? "REGULAR_VEHICLE" : "Car"), car},
                                  std::pair{std::string(foreign ? "pedestrian" : "Pedestrian"), ped}}) {
      const auto xy = foreign ? to_files(b[0], b[1]) : std::array<double, 2>{b[0], b[1]};
      txt << name << " " << xy[0] << " " << xy[1] << " " << b[2] + (foreign ? oz : 0) << " " << b[3] << " " << b[4]
          << " " << b[5] << " " << b[6] - (foreign ? yaw : 0) << " 42\n";
    }
  };
  write_frame("plain", false);
  write_frame("foreign", true);
  const sim::DatasetStats plain = sim::compute_frame_stats("plain", {{(dir / "plain.bin").string(), (dir / "plain.txt").string()}}, {});
  sim::LidarFrameLayout layout;
  layout.features = 5;
  layout.intensity_scale = 1.0 / 255;
  layout.sensor_origin = {ox, oy, oz};
  layout.yaw_deg = yaw * 180 / 3.14159265358979323846;
  const sim::DatasetStats foreign =
      sim::compute_frame_stats("foreign", {{(dir / "foreign.bin").string(), (dir / "foreign.txt").string()}}, layout);
  for (const sim::DatasetStats* s : {&plain, &foreign}) {
    ASSERT_EQ(s->frames, 1);
    ASSERT_EQ(s->classes.count("Car"), 1u);
    ASSERT_EQ(s->classes.count("Pedestrian"), 1u);
    const sim::ClassStats& c = s->classes.at("Car");
    // 15 m away: the [10, 20) bin, all 12 points inside.
    EXPECT_EQ(c.points_by_distance[1].n, 1);
    EXPECT_DOUBLE_EQ(c.points_by_distance[1].mean(), 12);
    EXPECT_NEAR(c.length.mean(), 4.2, 1e-9);
    EXPECT_DOUBLE_EQ(s->classes.at("Pedestrian").points_by_distance[0].mean(), 3);
  }
  EXPECT_EQ(foreign.realism.points, plain.realism.points);
  EXPECT_EQ(foreign.realism.ground, plain.realism.ground);
  EXPECT_EQ(foreign.realism.in_boxes, plain.realism.in_boxes);
  EXPECT_EQ(foreign.realism.background, plain.realism.background);
  EXPECT_EQ(foreign.realism.intensity, plain.realism.intensity);
  EXPECT_GT(plain.realism.ground, 100);  // the ground points ahead are in the front view

  // Bad label lines name the file, the line and the field.
  std::ofstream(dir / "bad.txt") << "# header\nCar 1 2 x 4 2 1.5 0\n";
  STAL3D_EXPECT_THROWS_WITH(
      sim::compute_frame_stats("bad", {{(dir / "plain.bin").string(), (dir / "bad.txt").string()}}, {}),
      "bad.txt:2: field 4 (z) must be a finite number, got 'x'");
  std::ofstream(dir / "short.txt") << "Car 1 2 3\n";
  STAL3D_EXPECT_THROWS_WITH(
      sim::compute_frame_stats("short", {{(dir / "plain.bin").string(), (dir / "short.txt").string()}}, {}),
      "short.txt:1: expected at least 8 fields");
  EXPECT_EQ(sim::kitti_class_name("BICYCLIST"), "Cyclist");
  EXPECT_EQ(sim::kitti_class_name("Truck"), "Truck");
  fs::remove_all(dir);
}

// A ring file (one uint8 per point, Argoverse 2's laser_number kept apart from the derived points)
// counts as a ring column would, aligned with the points before --min-range drops some of them;
// one of the wrong length, or a frame without one, is refused by name.
TEST(DatasetStats, RingFilesCountAsTheirColumnWould) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("stal3d_stats_rings_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  // Three rings at 2, -5 and -12 deg, 300 firings each at 6-16 m, and 40 placeholders within 1 m.
  const double deg = 3.14159265358979323846 / 180;
  std::vector<std::array<float, 5>> pts;
  for (int ring = 0; ring < 3; ++ring) {
    const double e = std::array<double, 3>{2, -5, -12}[ring] * deg;
    for (int a = 0; a < 300; ++a) {
      const double az = (a * 1.2 - 180) * deg, r = 6 + (a % 11);
      pts.push_back({static_cast<float>(r * std::cos(e) * std::cos(az)), static_cast<float>(r * std::cos(e) * std::sin(az)),
                     static_cast<float>(r * std::sin(e)), 0.3f, static_cast<float>(2 - ring)});
    }
  }
  for (int k = 0; k < 40; ++k) pts.push_back({0.5f, 0.01f * k, 0.0f, 0.0f, 9.0f});
  {
    std::ofstream five(dir / "five.bin", std::ios::binary), four(dir / "four.bin", std::ios::binary);
    std::ofstream rings(dir / "four.rings.u8", std::ios::binary), shorter(dir / "short.rings.u8", std::ios::binary);
    for (const auto& p : pts) {
      five.write(reinterpret_cast<const char*>(p.data()), 5 * sizeof(float));
      four.write(reinterpret_cast<const char*>(p.data()), 4 * sizeof(float));
      rings.put(static_cast<char>(p[4]));
    }
    for (size_t k = 1; k < pts.size(); ++k) shorter.put(static_cast<char>(pts[k][4]));
  }
  std::ofstream(dir / "none.txt") << "# no boxes\n";
  const std::string labels = (dir / "none.txt").string();
  sim::LidarFrameLayout five_columns;
  five_columns.features = 5;
  five_columns.min_range = 2;
  sim::BeamSource column;
  column.ring_column = 4;
  const sim::DatasetStats by_column =
      sim::compute_frame_stats("column", {{(dir / "five.bin").string(), labels}}, five_columns, column);
  sim::LidarFrameLayout four_columns;
  four_columns.min_range = 2;
  sim::BeamSource files;
  files.ring_files = true;
  const sim::DatasetStats by_file = sim::compute_frame_stats(
      "file", {{(dir / "four.bin").string(), labels, (dir / "four.rings.u8").string()}}, four_columns, files);
  const auto a = by_column.beams.by_elevation(), b = by_file.beams.by_elevation();
  ASSERT_EQ(a.size(), 3u);  // the placeholders' id 9 went with them
  ASSERT_EQ(b.size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(b[k].id, 2 - static_cast<int>(k));  // the ids count from the lowest ring
    EXPECT_EQ(b[k].id, a[k].id);
    EXPECT_EQ(b[k].returns, 300);
    EXPECT_EQ(b[k].returns, a[k].returns);
    EXPECT_DOUBLE_EQ(b[k].elevation_deg, a[k].elevation_deg);
  }
  EXPECT_NEAR(b[0].elevation_deg, 2.0, 1e-4);
  STAL3D_EXPECT_THROWS_WITH(
      sim::compute_frame_stats("short", {{(dir / "four.bin").string(), labels, (dir / "short.rings.u8").string()}},
                               four_columns, files),
      "short.rings.u8: 939 ring ids for the 940 points of");
  STAL3D_EXPECT_THROWS_WITH(
      sim::compute_frame_stats("none", {{(dir / "four.bin").string(), labels}}, four_columns, files),
      "four.bin: no ring file given for it");
  fs::remove_all(dir);
}

}  // namespace stal3d::test
