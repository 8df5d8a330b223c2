// Points in boxes against an independent corner-polygon test, boundary semantics, and the real
// KITTI frames with counts computed in the camera frame (shared/data/real/kitti_object/README.md).
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "box_test_utils.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/ops/points_in_boxes.h"
#include "support.h"

namespace stal3d::test {
namespace {

using ops::points_in_boxes_index;
using ops::points_in_boxes_mask;

class PointsInBoxesTest : public SeededTest {};

TEST_F(PointsInBoxesTest, MatchesCornerPolygonReference) {
  const at::Tensor boxes = boxes_of({{0, 0, 0, 4, 2, 2, 0.3}, {1, 1, 0.5, 2, 2, 1, -1.0},
                                     {-3, 2, 0, 1, 3, 2, 2.5}, {8, 8, 0, 1, 1, 1, 0}},
                                    at::kDouble);
  const at::Tensor points = at::rand({20000, 4}, at::kDouble) * at::tensor({12.0, 10.0, 3.0, 1.0}, at::kDouble) -
                            at::tensor({6.0, 4.0, 1.5, 0.0}, at::kDouble);
  const at::Tensor mask = points_in_boxes_mask(points, boxes);
  const at::Tensor index = points_in_boxes_index(points, boxes);
  ASSERT_EQ(mask.sizes(), (at::IntArrayRef{4, 20000}));
  const double* b = boxes.data_ptr<double>();
  const at::Tensor pc = points.contiguous();
  const double* p = pc.data_ptr<double>();
  int64_t inside_total = 0;
  for (int64_t i = 0; i < 20000; ++i) {
    int64_t first = -1;
    for (int64_t m = 0; m < 4; ++m) {
      const double* box = b + 7 * m;
      const bool in = inside_polygon(box, p[4 * i], p[4 * i + 1]) &&
                      std::fabs(p[4 * i + 2] - box[2]) <= box[5] / 2;
      ASSERT_EQ(mask[m][i].item<bool>(), in) << "point " << i << " box " << m;
      if (in && first < 0) first = m;
      inside_total += in;
    }
    ASSERT_EQ(index[i].item<int64_t>(), first) << "point " << i;
  }
  EXPECT_GT(inside_total, 1000);
}

TEST_F(PointsInBoxesTest, BoundarySemantics) {
  // z is inclusive at dz/2, x and y are strict.
  const at::Tensor box = boxes_of({{0, 0, 0, 2, 2, 2, 0}}, at::kDouble);
  const at::Tensor p = at::tensor({0.0, 0.0, 1.0,   0.0, 0.0, 1.0001,  0.9999, 0.0, 0.0,
                                   1.0, 0.0, 0.0,   0.0, -1.0, 0.0},
                                  at::kDouble)
                           .reshape({5, 3});
  const at::Tensor m = points_in_boxes_mask(p, box)[0];
  EXPECT_EQ(m[0].item<bool>(), true);
  EXPECT_EQ(m[1].item<bool>(), false);
  EXPECT_EQ(m[2].item<bool>(), true);
  EXPECT_EQ(m[3].item<bool>(), false);
  EXPECT_EQ(m[4].item<bool>(), false);
}

TEST_F(PointsInBoxesTest, EmptyInputsAndErrors) {
  const at::Tensor box = boxes_of({{0, 0, 0, 2, 2, 2, 0}});
  EXPECT_EQ(points_in_boxes_mask(at::zeros({0, 3}), box).sizes(), (at::IntArrayRef{1, 0}));
  EXPECT_EQ(points_in_boxes_index(at::zeros({3, 3}), at::zeros({0, 7})).sizes(), (at::IntArrayRef{3}));
  EXPECT_EQ(points_in_boxes_index(at::zeros({3, 3}), at::zeros({0, 7}))[0].item<int64_t>(), -1);
  STAL3D_EXPECT_THROWS_WITH(points_in_boxes_mask(at::zeros({3, 2}), box), "at least 3 columns");
  STAL3D_EXPECT_THROWS_WITH(points_in_boxes_mask(at::zeros({3, 3}, at::kDouble), box), "same dtype");
  STAL3D_EXPECT_THROWS_WITH(points_in_boxes_index(at::zeros({3, 3}), at::zeros({1, 8})), "7 columns");
}

// Counts from the fixture README, computed there in the camera frame (rect = R0_rect Tr_velo_to_cam,
// yaw about camera y): an independent path through the calibration.
struct FrameCounts {
  const char* frame;
  std::vector<std::pair<std::string, int>> objects;
};

TEST_F(PointsInBoxesTest, RealKittiLabelsContainTheirPoints) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  const std::vector<FrameCounts> frames = {
      {"000000", {{"Pedestrian", 376}}},
      {"000001", {{"Truck", 70}, {"Car", 9}, {"Cyclist", 18}}},
      {"000002", {{"Misc", 1351}, {"Car", 67}}}};
  for (const auto& f : frames) {
    const std::string root = real_data("kitti_object/training/");
    const at::Tensor points = io::load_points_bin(root + "velodyne/" + f.frame + ".bin", 4);
    const auto calib = data::load_kitti_calib(root + "calib/" + f.frame + ".txt");
    std::vector<double> flat;
    std::vector<std::string> names;
    for (const auto& o : data::load_kitti_objects(root + "label_2/" + f.frame + ".txt")) {
      if (o.type == "DontCare") continue;
      const auto b = data::camera_box_to_lidar(o.camera_box(), calib);
      flat.insert(flat.end(), b.begin(), b.end());
      names.push_back(o.type);
    }
    ASSERT_EQ(names.size(), f.objects.size()) << f.frame;
    const at::Tensor boxes = at::tensor(flat, at::kDouble).reshape({-1, 7}).to(at::kFloat);
    const at::Tensor counts = points_in_boxes_mask(points.narrow(1, 0, 3).contiguous(), boxes).sum(1);
    for (size_t k = 0; k < names.size(); ++k) {
      EXPECT_EQ(names[k], f.objects[k].first);
      const int expected = f.objects[k].second;
      // Points on a box face fall either way between the two frames' float rounding.
      EXPECT_NEAR(counts[k].item<int64_t>(), expected, std::max(2, expected / 200))
          << f.frame << " " << names[k];
    }
  }
}

}  // namespace
}  // namespace stal3d::test
