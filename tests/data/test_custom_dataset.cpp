// The custom (LiDAR-frame) layout: .bin and .npy points, label lines, split-less roots, class
// mapping, the virtual camera of its annotations, and the real nuScenes key frame read through it.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "data_fixtures.h"
#include "stal3d/data/custom_dataset.h"
#include "stal3d/data/dataset.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::test {
namespace {

// A minimal .npy writer (v1.0 header, C order) for the reader's tests.
void write_npy(const std::string& path, const at::Tensor& t) {
  const bool f8 = t.scalar_type() == at::kDouble;
  std::string header = "{'descr': '" + std::string(f8 ? "<f8" : "<f4") + "', 'fortran_order': False, 'shape': (" +
                       std::to_string(t.size(0)) + ", " + std::to_string(t.size(1)) + "), }";
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  const uint16_t len = static_cast<uint16_t>(header.size());
  out.put(static_cast<char>(len & 0xff)).put(static_cast<char>(len >> 8));
  out << header;
  const at::Tensor c = t.contiguous();
  out.write(reinterpret_cast<const char*>(c.data_ptr()), c.numel() * c.element_size());
}

data::DatasetConfig custom_config(const std::string& root) {
  data::DatasetConfig c;
  c.name = "custom_test";
  c.format = "custom";
  c.root = root;
  c.class_names = {"Car", "Pedestrian"};
  c.class_map = {{"car", "Car"}, {"pedestrian", "Pedestrian"}};
  c.other_names = {"barrier"};
  c.point_features = {"x", "y", "z"};
  c.point_cloud_range = {-75.2, -75.2, -2, 75.2, 75.2, 4};
  c.min_points_in_gt = 0;
  return c;
}

TEST(CustomDataset, BinAndNpyFramesWithoutSplitFile) {
  const std::string root = scratch_dir("custom_basic");
  at::manual_seed(0);
  const at::Tensor pts = at::rand({500, 4}, at::kDouble) * 20 - 10;
  const at::Tensor pts32 = pts.to(at::kFloat).contiguous();
  write_floats(root + "/points/b.bin", std::vector<float>(pts32.data_ptr<float>(), pts32.data_ptr<float>() + 2000));
  write_npy(root + "/points/a.npy", pts);
  write_text(root + "/labels/a.txt", "# a comment\n1 2 0.5 4 2 1.5 0.3 car\n\n-3 1 0.8 0.8 0.6 1.7 -1 pedestrian\n"
                                     "5 5 0 1 1 1 0 barrier\n");
  write_text(root + "/labels/b.txt", "");
  auto cfg = custom_config(root);
  cfg.shift_coor = {0, 0, 1.8};
  auto ds = data::make_dataset(cfg, "train");
  ASSERT_EQ(ds->frame_ids(), (std::vector<std::string>{"a", "b"}));
  const auto a = ds->load(0), b = ds->load(1);
  // The same points through .npy (float64) and .bin (float32), x y z only, shifted.
  EXPECT_TRUE(at::allclose(a.points, b.points));
  EXPECT_EQ(a.points.size(1), 3);
  EXPECT_TRUE(at::allclose(a.points.select(1, 2), pts.select(1, 2).to(at::kFloat) + 1.8));
  ASSERT_EQ(a.gt_boxes.size(0), 2);  // the barrier is known but not trained
  EXPECT_TRUE(at::allclose(a.gt_boxes[0], at::tensor({1.f, 2.f, 2.3f, 4.f, 2.f, 1.5f, 0.3f})));
  EXPECT_EQ(a.gt_classes[0].item<int64_t>(), 1);
  EXPECT_EQ(a.gt_classes[1].item<int64_t>(), 2);
  EXPECT_EQ(b.gt_boxes.size(0), 0);
  // Annotations: the virtual camera maps back to the original (unshifted) LiDAR boxes.
  const auto ann = ds->annotations(0);
  ASSERT_EQ(ann.objects.size(), 3u);
  EXPECT_EQ(ann.objects[0].type, "Car");
  EXPECT_EQ(ann.objects[2].type, "barrier");
  const auto lidar = data::camera_box_to_lidar(ann.objects[1].camera_box(), ds->calib(0));
  const std::array<double, 7> want{-3, 1, 0.8, 0.8, 0.6, 1.7, -1};
  for (int d = 0; d < 7; ++d) EXPECT_NEAR(lidar[d], want[d], 1e-9) << d;
  // The car ahead (x = 1 > 0) projects into the image with a positive-height box.
  EXPECT_GT(ann.objects[0].bbox[3] - ann.objects[0].bbox[1], 0);
}

// Found by fuzzing the reader (scripts/fuzz.sh, target points_npy): the header length and the
// shape come from the file, and a file of a few bytes made the reader allocate gigabytes (a v2
// header length of 4 GB) or multiply a fuzzed shape past int64. Each is now a clean error naming
// the file, checked against the file's size before anything is allocated.
TEST(CustomDataset, NpyHeadersThatLieAboutTheirSizeAreRefused) {
  const std::string dir = scratch_dir("npy_lies");
  auto write_raw = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(dir + "/" + name, std::ios::binary) << bytes;
    return dir + "/" + name;
  };
  // Version 2.0: a 4-byte header length, here 0xFFFFFFF0, in a 20-byte file.
  const std::string huge = write_raw("huge_header.npy", std::string("\x93NUMPY\x02\x00\xF0\xFF\xFF\xFF", 12) + "{'descr'");
  STAL3D_EXPECT_THROWS_WITH(data::load_points_npy(huge, 4), "huge_header.npy': truncated .npy header (4294967280 header bytes declared, 8 in the file)");
  auto npy = [&](const std::string& name, const std::string& dict, size_t data_bytes) {
    std::string header = dict;
    while ((10 + header.size() + 1) % 64) header += ' ';
    header += '\n';
    std::string b("\x93NUMPY\x01\x00", 8);
    b += static_cast<char>(header.size() & 0xff);
    b += static_cast<char>(header.size() >> 8);
    return write_raw(name, b + header + std::string(data_bytes, '\0'));
  };
  // A shape whose byte count overflows int64 (2^62 points of 16 bytes), over 32 data bytes.
  const std::string overflow =
      npy("overflow.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (4611686018427387904, 4), }", 32);
  STAL3D_EXPECT_THROWS_WITH(data::load_points_npy(overflow, 4),
                            "shape (4611686018427387904, 4) needs 16 bytes per point, the file holds 32 data bytes");
  const std::string negative = npy("negative.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (-2, 4), }", 32);
  STAL3D_EXPECT_THROWS_WITH(data::load_points_npy(negative, 4), "shape (-2, 4) needs 16 bytes per point");
  const std::string no_tuple = npy("no_tuple.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': 2, 4) }", 32);
  STAL3D_EXPECT_THROWS_WITH(data::load_points_npy(no_tuple, 4), "the .npy shape is not a tuple");
  // The honest file of the same size still reads.
  const std::string good = npy("good.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 4), }", 32);
  EXPECT_EQ(data::load_points_npy(good, 4).sizes(), (std::vector<int64_t>{2, 4}));
}

TEST(CustomDataset, WriterRoundTripAndSplitFiles) {
  const std::string root = scratch_dir("custom_split");
  at::manual_seed(1);
  std::vector<at::Tensor> points;
  for (const char* id : {"f0", "f1", "f2"}) {
    points.push_back(at::rand({50, 4}) * 10);
    data::write_custom_frame(root, id, points.back(),
                             {{{0.5, 0.25, 0.5, 2, 1, 1.5, -0.7}, "car"}, {{3, 3, 0, 1, 1, 1, 0.1}, "pedestrian"}});
  }
  data::write_custom_split(root, "val", {"f2", "f0"});
  auto cfg = custom_config(root);
  cfg.point_features = {"x", "y", "z", "intensity"};
  auto ds = data::make_dataset(cfg, "val");
  EXPECT_EQ(ds->frame_ids(), (std::vector<std::string>{"f2", "f0"}));
  const auto f = ds->load(0);
  EXPECT_TRUE(f.points.equal(points[2]));
  EXPECT_TRUE(at::allclose(f.gt_boxes, at::tensor({0.5f, 0.25f, 0.5f, 2.f, 1.f, 1.5f, -0.7f, 3.f, 3.f, 0.f, 1.f, 1.f,
                                                   1.f, 0.1f}).view({2, 7})));
  EXPECT_TRUE(f.gt_classes.equal(at::tensor({1, 2}, at::kLong)));
  auto all = data::make_dataset(cfg, "train");
  EXPECT_EQ(all->size(), 3);  // no train.txt: every frame
  all->keep_first(2);
  EXPECT_EQ(all->frame_ids(), (std::vector<std::string>{"f0", "f1"}));
  all->keep_first(5);
  EXPECT_EQ(all->size(), 2);
}

TEST(CustomDataset, RealNuScenesKeyFrameCountsMatchTheAnnotations) {
  STAL3D_REQUIRE_REAL_DATA("nuscenes_mini_demo");
  // labels_lidar.txt carries num_lidar_pts; convert to the custom layout and count again.
  const std::string root = scratch_dir("custom_nuscenes");
  const std::string src = real_data("nuscenes_mini_demo/");
  std::filesystem::create_directories(root + "/points");
  std::filesystem::copy_file(src + "samples/LIDAR_TOP/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin",
                             root + "/points/ca9a282c.bin");
  std::ifstream in(src + "labels_lidar.txt");
  std::string line, labels;
  std::vector<int64_t> expected;
  for (; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    std::string cls;
    double v[8];
    s >> cls;
    for (double& x : v) s >> x;
    std::ostringstream out;
    out.precision(9);
    for (int k = 0; k < 7; ++k) out << v[k] << " ";
    labels += out.str() + cls + "\n";
    expected.push_back(static_cast<int64_t>(v[7]));
  }
  write_text(root + "/labels/ca9a282c.txt", labels);
  auto cfg = custom_config(root);
  cfg.raw_point_features = {"x", "y", "z", "intensity", "ring"};
  cfg.point_features = {"x", "y", "z", "intensity"};
  cfg.class_names = {"Car", "Pedestrian", "Cyclist"};
  cfg.class_map = {{"car", "Car"}, {"pedestrian", "Pedestrian"}, {"bicycle", "Cyclist"}};
  cfg.other_names = {"barrier", "bus", "construction_vehicle", "ignore", "traffic_cone", "truck"};
  cfg.point_cloud_range = {-200, -200, -10, 200, 200, 10};
  cfg.remove_outside_boxes = false;
  auto ds = data::make_dataset(cfg, "train");
  const auto f = ds->load(0);
  EXPECT_EQ(f.points.size(0), 34688);
  ASSERT_EQ(f.gt_boxes.size(0), 8 + 30 + 1);
  const at::Tensor counts = ops::points_in_boxes_mask(f.points.narrow(1, 0, 3).contiguous(), f.gt_boxes).sum(1);
  // The trained boxes in file order.
  std::vector<int64_t> want;
  {
    std::ifstream again(src + "labels_lidar.txt");
    size_t k = 0;
    for (; std::getline(again, line);) {
      if (line.empty() || line[0] == '#') continue;
      const std::string cls = line.substr(0, line.find(' '));
      if (cls == "car" || cls == "pedestrian" || cls == "bicycle") want.push_back(expected[k]);
      ++k;
    }
  }
  int exact = 0;
  for (size_t k = 0; k < want.size(); ++k) {
    exact += counts[k].item<int64_t>() == want[k];
    EXPECT_LE(std::abs(counts[k].item<int64_t>() - want[k]), 16) << "box " << k;
  }
  EXPECT_GE(exact, static_cast<int>(want.size()) * 3 / 4);
}

}  // namespace
}  // namespace stal3d::test
