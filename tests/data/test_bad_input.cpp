// Bad input: each error names the file (and line) and what was expected; skip_bad_frames skips and
// logs instead of failing, and nothing is dropped silently.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "data_fixtures.h"
#include "stal3d/data/data_loader.h"
#include "stal3d/data/dataset.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

data::DatasetConfig custom_config(const std::string& root) {
  data::DatasetConfig c;
  c.name = "bad";
  c.format = "custom";
  c.root = root;
  c.class_names = {"Car"};
  c.point_cloud_range = {-75.2, -75.2, -2, 75.2, 75.2, 4};
  c.min_points_in_gt = 0;
  return c;
}

std::string custom_root(const std::string& name, const std::string& label) {
  const std::string root = scratch_dir(name);
  write_floats(root + "/points/0.bin", {1, 1, 0, 0.5f, 2, 2, 0, 0.5f});
  write_text(root + "/labels/0.txt", label);
  return root;
}

TEST(DataBadInput, TruncatedBin) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  const std::string root = real_kitti_root("bad_truncated", {"000000"});
  fs::resize_file(root + "/training/velodyne/000000.bin", 4 * 4 * 100 + 6);
  auto ds = data::make_dataset(kitti_config(root), "train");
  STAL3D_EXPECT_THROWS_WITH(ds->load(0), "000000.bin' has 1606 bytes, not a multiple of the point stride 16");
}

TEST(DataBadInput, NonFinitePoints) {
  const std::string root = custom_root("bad_nan", "");
  write_floats(root + "/points/0.bin", {1, 1, 0, 0.5f, 2, NAN, 0, 0.5f});
  auto ds = data::make_dataset(custom_config(root), "train");
  STAL3D_EXPECT_THROWS_WITH(ds->load(0), "0.bin': point 1 has a non-finite value");
  // A non-finite feature column that is used is caught too.
  write_floats(root + "/points/0.bin", {1, 1, 0, 0.5f, 2, 2, 0, INFINITY});
  auto cfg = custom_config(root);
  cfg.point_features = {"x", "y", "z", "intensity"};
  STAL3D_EXPECT_THROWS_WITH(data::make_dataset(cfg, "train")->load(0), "0.bin': point 1 has a non-finite value");
}

TEST(DataBadInput, LabelLines) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto ds = data::make_dataset(custom_config(custom_root("bad_fields", "1 2 3 4 5 6 Car\n")), "train");
  STAL3D_EXPECT_THROWS_WITH(ds->load(0), "0.txt:1: expected 8 fields 'x y z dx dy dz heading class', got 7");
  ds = data::make_dataset(custom_config(custom_root("bad_number", "\n1 2 3 4 five 6 0 Car\n")), "train");
  STAL3D_EXPECT_THROWS_WITH(ds->load(0), "0.txt:2: field 5 (dy) must be a finite number, got 'five'");
  const std::string root = real_kitti_root("bad_kitti_line", {"000000"});
  write_text(root + "/training/label_2/000000.txt", "Pedestrian 0.00 0 -0.20 712.40 143.00 810.73\n");
  ds = data::make_dataset(kitti_config(root), "train");
  STAL3D_EXPECT_THROWS_WITH(ds->load(0), "000000.txt:1: a KITTI object line has 15 fields");
}

// Absurd but finite values (io/input_limits.h): refused, naming the file, the line or point and
// the field, by every reader of ground truth and points.
TEST(DataBadInput, AbsurdCoordinatesAndSizesAreRefused) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  for (const auto& [name, label, message] :
       {std::tuple{"absurd_size", "1 2 3 4 500 2 0 Car\n", "0.txt:1: field dy is 500, expected a size in (0, 100] m"},
        {"zero_size", "1 2 3 4 1.8 0 0 Car\n", "0.txt:1: field dz is 0, expected a size in (0, 100] m"},
        {"far_box", "1 2e5 3 4 1.8 1.5 0 Car\n", "0.txt:1: field y is 200000, beyond +-10000 m"}}) {
    SCOPED_TRACE(name);
    STAL3D_EXPECT_THROWS_WITH(data::make_dataset(custom_config(custom_root(name, label)), "train")->load(0), message);
  }
  const std::string points = custom_root("far_point", "");
  write_floats(points + "/points/0.bin", {1, 1, 0, 0.5f, 1e30f, 2, 0, 0.5f});
  STAL3D_EXPECT_THROWS_WITH(data::make_dataset(custom_config(points), "train")->load(0),
                            "0.bin': point 1 has a coordinate beyond +-10000 m");
  // KITTI ground truth: a labelled object with a negative size is refused; DontCare lines, which the
  // format fills with -1 sizes at -1000 m, pass.
  const std::string root = real_kitti_root("absurd_kitti", {"000000"});
  write_text(root + "/training/label_2/000000.txt",
             "DontCare -1 -1 -10 503.89 169.71 590.61 190.13 -1 -1 -1 -1000 -1000 -1000 -10\n"
             "Car 0.00 0 -1.5 100 150 200 250 1.5 1.6 -3.9 2.0 1.6 10.0 0.1\n");
  auto ds = data::make_dataset(kitti_config(root), "train");
  STAL3D_EXPECT_THROWS_WITH(ds->load(0), "000000.txt:2 (Car): field l is -3.9, expected a size in (0, 100] m");
}

TEST(DataBadInput, UnknownClassNames) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto ds = data::make_dataset(custom_config(custom_root("bad_class", "1 1 0 4 2 1.5 0 Car\n1 1 0 4 2 1.5 0 Kar\n")),
                               "train");
  STAL3D_EXPECT_THROWS_WITH(ds->load(0), "0.txt:2: unknown class name 'Kar' (expected one of: Car");
  const std::string root = real_kitti_root("bad_kitti_class", {"000000"});
  write_text(root + "/training/label_2/000000.txt",
             "Alien 0.00 0 -0.20 712.40 143.00 810.73 307.92 1.89 0.48 1.20 1.84 1.47 8.41 0.01\n");
  ds = data::make_dataset(kitti_config(root), "train");
  STAL3D_EXPECT_THROWS_WITH(ds->load(0), "000000.txt:1: unknown class name 'Alien'");
}

TEST(DataBadInput, MissingFilesAndEmptySplit) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  std::string root = real_kitti_root("bad_missing_calib", {"000000", "000001"});
  fs::remove(root + "/training/calib/000001.txt");
  STAL3D_EXPECT_THROWS_WITH(data::make_dataset(kitti_config(root), "train"),
                            "frame '000001' of '" + root + "/ImageSets/train.txt': missing file '" + root +
                                "/training/calib/000001.txt'");
  root = real_kitti_root("bad_missing_label", {"000000", "000001"});
  fs::remove(root + "/training/label_2/000000.txt");
  STAL3D_EXPECT_THROWS_WITH(data::make_dataset(kitti_config(root), "train"), "training/label_2/000000.txt'");
  write_text(root + "/ImageSets/empty.txt", "\n\n");
  STAL3D_EXPECT_THROWS_WITH(data::make_dataset(kitti_config(root), "empty"),
                            "ImageSets/empty.txt' is empty (expected one frame id per line)");
  STAL3D_EXPECT_THROWS_WITH(data::make_dataset(kitti_config(root), "nosuch"), "ImageSets/nosuch.txt' is missing");
}

TEST(DataBadInput, SkipBadFramesLogsAndSkips) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  std::string root = real_kitti_root("bad_skip", {"000000", "000001", "000002"});
  fs::remove(root + "/training/calib/000001.txt");
  fs::resize_file(root + "/training/velodyne/000002.bin", 1001);
  auto cfg = kitti_config(root);
  cfg.skip_bad_frames = true;
  testing::internal::CaptureStderr();
  auto ds = data::make_dataset(cfg, "train");
  EXPECT_EQ(ds->frame_ids(), (std::vector<std::string>{"000000", "000002"}));
  ASSERT_EQ(ds->skipped_frames().size(), 1u);
  EXPECT_NE(ds->skipped_frames()[0].find("calib/000001.txt"), std::string::npos);
  // The truncated point file is found at load time: the loader logs it and the batch has one frame.
  data::LoaderOptions opt;
  opt.batch_size = 2;
  opt.num_workers = 0;
  opt.voxels = {{0.1, 0.1, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, 5, 16000};
  data::DataLoader loader(ds, opt);
  const auto batch = loader.next();
  const std::string log = testing::internal::GetCapturedStderr();
  ASSERT_TRUE(batch.has_value());
  EXPECT_EQ(batch->batch_size, 1);
  EXPECT_EQ(batch->frame_ids, std::vector<std::string>{"000000"});
  EXPECT_NE(log.find("skipping bad frame: frame '000001'"), std::string::npos) << log;
  EXPECT_NE(log.find("skipping bad frame '000002'"), std::string::npos) << log;
  EXPECT_NE(log.find("not a multiple of the point stride"), std::string::npos) << log;
}

TEST(DataBadInput, ConfigErrorsNameTheKey) {
  const nlohmann::json good = {{"format", "kitti"}, {"root", "x"}, {"class_names", {"Car"}},
                               {"point_cloud_range", {0, -40, -3, 70.4, 40, 1}}};
  EXPECT_NO_THROW(data::parse_dataset_config(good, "ok.json"));
  auto bad = good;
  bad["shift_coors"] = {0, 0, 1.6};
  STAL3D_EXPECT_THROWS_WITH(data::parse_dataset_config(bad, "typo.json"), "typo.json: shift_coors: unknown key");
  bad = good;
  bad["class_map"] = {{"Van", "Truck"}};
  STAL3D_EXPECT_THROWS_WITH(data::parse_dataset_config(bad, "map.json"),
                            "map.json: class_map.Van: class 'Truck' is not in class_names");
  bad = good;
  bad["point_features"] = {"x", "y", "z", "elongation"};
  STAL3D_EXPECT_THROWS_WITH(data::parse_dataset_config(bad, "feat.json"), "'elongation' is not in raw_point_features");
  bad = good;
  bad["augmentations"] = {{{"name", "random_world_flip"}, {"axis", {"x"}}}};
  STAL3D_EXPECT_THROWS_WITH(data::parse_dataset_config(bad, "aug.json"), "aug.json: augmentations[0].axis: unknown key");
  bad["augmentations"] = {{{"name", "gt_sampling"}, {"sample_groups", {{"Truck", 3}}}}};
  STAL3D_EXPECT_THROWS_WITH(data::parse_dataset_config(bad, "aug.json"),
                            "aug.json: augmentations[0].sample_groups.Truck: unknown class 'Truck'");
  bad["augmentations"] = {{{"name", "random_object_rotation"}, {"angle", {-1, 1}}, {"prob", 1.5}}};
  STAL3D_EXPECT_THROWS_WITH(data::parse_dataset_config(bad, "aug.json"),
                            "aug.json: augmentations[0].prob: expected a number in [0, 1], got 1.5");
}

}  // namespace
}  // namespace stal3d::test
