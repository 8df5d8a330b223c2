// The KITTI-layout dataset on the real frames: camera <-> LiDAR conversion, class mapping, shift,
// range and FOV filtering, point counts in the labelled boxes, pseudo-label injection.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "data_fixtures.h"
#include "stal3d/data/dataset.h"
#include "stal3d/data/kitti_dataset.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::test {
namespace {

std::string real_dir() { return real_data("kitti_object/training/"); }

TEST(KittiDataset, BoxesReprojectToTheOriginalLabels) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto cfg = kitti_config(real_kitti_root("kitti_reproject"));
  cfg.shift_coor = {0, 0, 1.6};
  auto ds = data::make_dataset(cfg, "train");
  ASSERT_EQ(ds->size(), 3);
  for (int64_t i = 0; i < ds->size(); ++i) {
    const auto f = ds->load(i);
    const auto calib = ds->calib(i);
    // The trained labels of the file, in file order.
    std::vector<data::KittiObject> trained;
    for (const auto& o : data::load_kitti_objects(real_dir() + "label_2/" + f.id + ".txt"))
      if (o.type == "Car" || o.type == "Pedestrian" || o.type == "Cyclist") trained.push_back(o);
    ASSERT_EQ(f.gt_boxes.size(0), static_cast<int64_t>(trained.size())) << f.id;
    for (size_t k = 0; k < trained.size(); ++k) {
      std::array<double, 7> b;
      for (int d = 0; d < 7; ++d) b[d] = f.gt_boxes[k][d].item<double>();
      b[2] -= 1.6;  // undo SHIFT_COOR
      const auto cam = data::lidar_box_to_camera(b, calib);
      const auto want = trained[k].camera_box();
      for (int d = 0; d < 6; ++d) EXPECT_NEAR(cam[d], want[d], 1e-4) << f.id << " box " << k << " field " << d;
      EXPECT_NEAR(std::remainder(cam[6] - want[6], 2 * M_PI), 0.0, 1e-4);
      const int64_t cls = f.gt_classes[k].item<int64_t>();
      EXPECT_EQ(cfg.class_names[cls - 1], trained[k].type);
    }
    EXPECT_TRUE(f.gt_scores.eq(1).all().item<bool>());
  }
}

TEST(KittiDataset, VisibleObjectsContainPointsAndShiftMovesEverything) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto cfg = kitti_config(real_kitti_root("kitti_points"));
  cfg.point_cloud_range = {-200, -200, -10, 200, 200, 10};  // nothing is range-filtered
  auto plain = data::make_dataset(cfg, "train");
  cfg.shift_coor = {0, 0, 1.6};
  auto shifted = data::make_dataset(cfg, "train");
  for (int64_t i = 0; i < plain->size(); ++i) {
    const auto a = plain->load(i), b = shifted->load(i);
    const at::Tensor raw = io::load_points_bin(real_dir() + "velodyne/" + a.id + ".bin", 4);
    ASSERT_EQ(a.points.size(0), raw.size(0));
    EXPECT_TRUE(at::allclose(a.points, raw));
    EXPECT_TRUE(at::allclose(b.points.select(1, 2), raw.select(1, 2) + 1.6));
    EXPECT_TRUE(at::allclose(b.gt_boxes.select(1, 2), a.gt_boxes.select(1, 2) + 1.6));
    // Counts in the shifted frame equal those in the raw frame and are positive for every car
    // (the README's table: 9 and 67 points for the two cars).
    const at::Tensor na = ops::points_in_boxes_mask(a.points.narrow(1, 0, 3).contiguous(), a.gt_boxes).sum(1);
    const at::Tensor nb = ops::points_in_boxes_mask(b.points.narrow(1, 0, 3).contiguous(), b.gt_boxes).sum(1);
    EXPECT_TRUE(na.equal(nb));
    for (int64_t k = 0; k < a.gt_boxes.size(0); ++k)
      if (a.gt_classes[k].item<int64_t>() == 1) {
        EXPECT_GT(na[k].item<int64_t>(), 0) << a.id << " car " << k;
      }
  }
}

TEST(KittiDataset, ClassMapAndAnnotationsKeepEverything) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto cfg = kitti_config(real_kitti_root("kitti_classes", {"000001"}));
  cfg.class_names = {"Car"};
  cfg.class_map = {{"Truck", "Car"}};
  auto ds = data::make_dataset(cfg, "train");
  const auto f = ds->load(0);
  // 000001: Truck, Car, Cyclist, 4 DontCare -> Truck and Car are trained as Car.
  EXPECT_EQ(f.gt_boxes.size(0), 2);
  EXPECT_TRUE(f.gt_classes.eq(1).all().item<bool>());
  const auto ann = ds->annotations(0);
  EXPECT_EQ(ann.objects.size(), data::load_kitti_objects(real_dir() + "label_2/000001.txt").size());
  int dont_care = 0;
  for (const auto& o : ann.objects) dont_care += o.type == "DontCare";
  EXPECT_EQ(dont_care, 4);
  EXPECT_TRUE(ds->has_labels());
}

TEST(KittiDataset, FovOnlyKeepsExactlyTheProjectingPoints) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto cfg = kitti_config(real_kitti_root("kitti_fov", {"000002"}));
  cfg.fov_points_only = true;
  cfg.point_cloud_range = {-200, -200, -10, 200, 200, 10};  // only the FOV filter acts
  auto ds = data::make_dataset(cfg, "train");
  const auto f = ds->load(0);
  const auto calib = ds->calib(0);
  const at::Tensor raw = io::load_points_bin(real_dir() + "velodyne/000002.bin", 4);
  // Brute force with the calibration's own point functions.
  std::vector<float> keep;
  auto r = raw.accessor<float, 2>();
  for (int64_t i = 0; i < raw.size(0); ++i) {
    double depth = 0;
    const auto uv = calib.rect_to_image(calib.lidar_to_rect({r[i][0], r[i][1], r[i][2]}), &depth);
    if (depth >= 0 && uv.x() >= 0 && uv.x() < 1242 && uv.y() >= 0 && uv.y() < 375)
      keep.insert(keep.end(), {r[i][0], r[i][1], r[i][2], r[i][3]});
  }
  const at::Tensor want = at::tensor(keep, at::kFloat).view({-1, 4});
  ASSERT_EQ(f.points.size(0), want.size(0));
  EXPECT_TRUE(at::allclose(f.points, want));
  EXPECT_LT(f.points.size(0), raw.size(0) / 3);  // the front camera sees about a quarter of the scan
}

TEST(KittiDataset, RangeAndMinPointFilters) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto cfg = kitti_config(real_kitti_root("kitti_range", {"000001"}));
  cfg.point_cloud_range = {0, -40, -3, 50, 40, 1};
  cfg.min_points_in_gt = 10;
  auto ds = data::make_dataset(cfg, "train");
  const auto f = ds->load(0);
  const at::Tensor x = f.points.select(1, 0), y = f.points.select(1, 1);
  EXPECT_TRUE(x.ge(0).logical_and(x.le(50)).logical_and(y.ge(-40)).logical_and(y.le(40)).all().item<bool>());
  // ... and every raw point inside x/y is kept, whatever its z (z is the voxelizer's business).
  int64_t inside = 0;
  const at::Tensor raw = io::load_points_bin(real_dir() + "velodyne/000001.bin", 4);
  auto r = raw.accessor<float, 2>();
  for (int64_t i = 0; i < raw.size(0); ++i) inside += r[i][0] >= 0 && r[i][0] <= 50 && r[i][1] >= -40 && r[i][1] <= 40;
  EXPECT_EQ(f.points.size(0), inside);
  // Truck 69.4 m and Car 60.8 m are beyond x = 50 (and the car has 9 points); the Cyclist at 46.1 m
  // with 18 points stays.
  ASSERT_EQ(f.gt_boxes.size(0), 1);
  EXPECT_EQ(f.gt_classes[0].item<int64_t>(), 3);
  const at::Tensor n = ops::points_in_boxes_mask(f.points.narrow(1, 0, 3).contiguous(), f.gt_boxes).sum(1);
  EXPECT_TRUE(n.ge(10).all().item<bool>());
  auto all = kitti_config(cfg.root);
  const auto g = data::make_dataset(all, "train")->load(0);
  EXPECT_LT(f.gt_boxes.size(0), g.gt_boxes.size(0));
  EXPECT_LT(f.points.size(0), g.points.size(0));
}

TEST(KittiDataset, PseudoLabelsReplaceLabelsAndEmptyFramesStayValid) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto cfg = kitti_config(real_kitti_root("kitti_pseudo"));
  auto ds = data::make_dataset(cfg, "train");
  const auto own = ds->load(2);
  auto labels = std::make_shared<std::map<std::string, data::PseudoLabels>>();
  data::PseudoLabels p;
  p.boxes = own.gt_boxes.clone();
  p.boxes.select(1, 3).add_(0.1);
  p.classes = at::full({own.gt_boxes.size(0)}, -1, at::kLong);
  p.scores = at::full({own.gt_boxes.size(0)}, 0.4f, at::kFloat);
  (*labels)["000002"] = p;
  ds->set_pseudo_labels(labels);
  const auto a = ds->load(2), b = ds->load(0);
  EXPECT_TRUE(at::allclose(a.gt_boxes, p.boxes));
  EXPECT_TRUE(a.gt_classes.eq(-1).all().item<bool>());
  EXPECT_TRUE(at::allclose(a.gt_scores, p.scores));
  EXPECT_EQ(b.gt_boxes.size(0), 0);  // no entry: zero boxes, not a resample
  EXPECT_EQ(b.gt_boxes.size(1), 7);
  EXPECT_GT(b.points.size(0), 0);
  ds->set_pseudo_labels(nullptr);
  EXPECT_TRUE(ds->load(0).gt_boxes.size(0) > 0);
  // Out-of-range class ids are refused up front.
  (*labels)["000000"] = data::PseudoLabels{at::zeros({1, 7}), at::full({1}, 7, at::kLong), at::ones({1})};
  STAL3D_EXPECT_THROWS_WITH(ds->set_pseudo_labels(labels), "class ids must be +-1..3");
}

}  // namespace
}  // namespace stal3d::test
