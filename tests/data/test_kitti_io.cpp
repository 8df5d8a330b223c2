// KITTI calib/label parsing and the camera <-> LiDAR box conversion on the real frames.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "support.h"

namespace stal3d::test {
namespace {

std::string write_temp(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / "stal3d_test_kitti_io";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

TEST(KittiIo, CameraLidarRoundTripOnRealFrames) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  for (const char* frame : {"000000", "000001", "000002"}) {
    const std::string root = real_data("kitti_object/training/");
    const auto calib = data::load_kitti_calib(root + "calib/" + frame + ".txt");
    for (const auto& o : data::load_kitti_objects(root + "label_2/" + frame + ".txt")) {
      const auto lidar = data::camera_box_to_lidar(o.camera_box(), calib);
      const auto back = data::lidar_box_to_camera(lidar, calib);
      const auto cam = o.camera_box();
      for (int k = 0; k < 6; ++k) EXPECT_NEAR(back[k], cam[k], 1e-4) << frame << " field " << k;
      EXPECT_NEAR(std::remainder(back[6] - cam[6], 2 * M_PI), 0.0, 1e-9);
      // The centre is raised by h/2 along LiDAR z, which the calibration maps to camera -y up to
      // the small tilt of Tr_velo_to_cam (OpenPCDet's conversion adds h/2 in the LiDAR frame).
      EXPECT_NEAR(calib.lidar_to_rect({lidar[0], lidar[1], lidar[2]}).y(), o.y - o.h / 2, 1e-3);
      EXPECT_EQ(lidar[3], o.l);
      EXPECT_EQ(lidar[4], o.w);
      EXPECT_EQ(lidar[5], o.h);
    }
  }
}

TEST(KittiIo, LidarToImageProjectsInsideTheBox2d) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  // The projection of a car's LiDAR centre lands inside its labelled 2-D box.
  const std::string root = real_data("kitti_object/training/");
  const auto calib = data::load_kitti_calib(root + "calib/000002.txt");
  for (const auto& o : data::load_kitti_objects(root + "label_2/000002.txt")) {
    if (o.type != "Car") continue;
    const auto b = data::camera_box_to_lidar(o.camera_box(), calib);
    double depth = 0;
    const auto uv = calib.rect_to_image(calib.lidar_to_rect({b[0], b[1], b[2]}), &depth);
    EXPECT_GT(depth, 0);
    EXPECT_GT(uv.x(), o.bbox[0]);
    EXPECT_LT(uv.x(), o.bbox[2]);
    EXPECT_GT(uv.y(), o.bbox[1]);
    EXPECT_LT(uv.y(), o.bbox[3]);
  }
}

TEST(KittiIo, LabelFieldsParsed) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  const auto objs = data::load_kitti_objects(real_data("kitti_object/training/label_2/000000.txt"));
  ASSERT_EQ(objs.size(), 1u);
  EXPECT_EQ(objs[0].type, "Pedestrian");
  EXPECT_FALSE(objs[0].has_score);
  const auto det = data::parse_kitti_object(
      "Car -1 -1 -1.5 10 20 110 80 1.5 1.6 3.9 1.0 1.7 20.0 -1.57 0.87", "results.txt", 3);
  EXPECT_TRUE(det.has_score);
  EXPECT_DOUBLE_EQ(det.score, 0.87);
  EXPECT_DOUBLE_EQ(det.l, 3.9);
}

TEST(KittiIo, BadFilesNameFileLineAndField) {
  STAL3D_EXPECT_THROWS_WITH(data::load_kitti_objects("/nonexistent/label.txt"), "/nonexistent/label.txt");
  const std::string short_line = write_temp("short.txt", "Car 0 0 0 1 2 3 4 1 1 1\n");
  STAL3D_EXPECT_THROWS_WITH(data::load_kitti_objects(short_line), "short.txt:1: a KITTI object line has 15 fields");
  const std::string nan_line =
      write_temp("nan.txt", "Car 0 0 0 1 2 3 4 1 1 1 1 1 1 0\nCar 0 0 0 1 2 3 4 1 1 x 1 1 1 0\n");
  STAL3D_EXPECT_THROWS_WITH(data::load_kitti_objects(nan_line), "nan.txt:2: field 11 (l)");
  // Ground truth is held to io/input_limits.h; a result file is a model's, scored however bad.
  const std::string huge = write_temp("huge.txt", "Car 0 0 0 1 2 3 4 1.5 1.6 3.9 1 1 1 0\nTruck 0 0 0 1 2 3 4 1e6 2 8 1 1 1 0\n");
  STAL3D_EXPECT_THROWS_WITH(data::load_kitti_labels(huge), "huge.txt:2 (Truck): field h is 1e+06, expected a size in (0, 100] m");
  EXPECT_EQ(data::load_kitti_objects(huge).size(), 2u);
  const std::string calib = write_temp("calib.txt", "P2: 1 2 3\nR0_rect: 1 0 0 0 1 0 0 0 1\n");
  STAL3D_EXPECT_THROWS_WITH(data::load_kitti_calib(calib), "calib.txt:1: P2 must have 12 values");
  const std::string no_tr = write_temp("calib2.txt", "P2: 1 0 0 0 0 1 0 0 0 0 1 0\nR0_rect: 1 0 0 0 1 0 0 0 1\n");
  STAL3D_EXPECT_THROWS_WITH(data::load_kitti_calib(no_tr), "missing calibration key 'Tr_velo_to_cam'");
}

TEST(PointCloudIo, TruncatedAndNonFiniteFilesAreRejected) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  const std::string truncated = write_temp("truncated.bin", std::string(4 * 4 * 3 + 2, '\0'));
  STAL3D_EXPECT_THROWS_WITH(io::load_points_bin(truncated, 4), "not a multiple of the point stride 16");
  const float bad[8] = {1, 2, 3, 0, 1, NAN, 3, 0};
  const std::string nan_file = write_temp("nan.bin", std::string(reinterpret_cast<const char*>(bad), sizeof(bad)));
  STAL3D_EXPECT_THROWS_WITH(io::load_points_bin(nan_file, 4), "point 1 has a non-finite value");
  const float far[8] = {1, 2, 3, 0, 1, 2, -3e4f, 0};
  const std::string far_file = write_temp("far.bin", std::string(reinterpret_cast<const char*>(far), sizeof(far)));
  STAL3D_EXPECT_THROWS_WITH(io::load_points_bin(far_file, 4), "point 1 has a coordinate beyond +-10000 m");
  STAL3D_EXPECT_THROWS_WITH(io::load_points_bin("/nonexistent.bin", 4), "cannot open point file");
  const at::Tensor p = io::load_points_bin(real_data("kitti_object/training/velodyne/000001.bin"), 4);
  EXPECT_EQ(p.size(0), 120268);
}

}  // namespace
}  // namespace stal3d::test
