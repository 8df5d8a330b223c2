// The parallel kernels give the same bits on any thread count (issue 21). ThreadSanitizer cannot
// judge them: their parallel regions are OpenMP's, and Debian's libgomp is not instrumented, so
// every write before a region looks like a race with the reads inside it (results/reliability.md).
// A race on shared state would show up here as results that change with the thread count. The
// inputs are large enough for each kernel's grain to split them over 2 and 3 threads; the kernels
// not listed here have such tests beside their other tests (voxelize, sparse convolution, batch
// norm + ReLU, group_points backward, KITTI evaluation).

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <functional>
#include <vector>

#include "stal3d/ops/ball_query.h"
#include "stal3d/ops/group_points.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/ops/point_sampling.h"
#include "stal3d/ops/points_in_boxes.h"
#include "support.h"

namespace stal3d::test {
namespace {

class ThreadCountTest : public SeededTest {
 protected:
  void TearDown() override { at::set_num_threads(threads_); }
  // The kernel's result on 1, 2 and 3 threads; each must equal the first bit for bit.
  void expect_same_on_any_thread_count(const std::function<at::Tensor()>& kernel, const char* what) {
    at::set_num_threads(1);
    const at::Tensor one = kernel();
    for (const int t : {2, 3}) {
      at::set_num_threads(t);
      EXPECT_TRUE(at::equal(kernel(), one)) << what << " on " << t << " threads";
    }
  }
  const int threads_ = at::get_num_threads();
};

// Boxes (x, y, z, dx, dy, dz, heading) scattered over a 40 m square, many of them overlapping.
at::Tensor random_boxes(int64_t n) {
  const at::Tensor centre = at::rand({n, 3}, at::kDouble) * at::tensor({40.0, 40.0, 2.0}, at::kDouble);
  const at::Tensor size = at::rand({n, 3}, at::kDouble) * 4 + 0.5;
  const at::Tensor heading = (at::rand({n, 1}, at::kDouble) * 2 - 1) * 3.14159265358979;
  return at::cat({centre, size, heading}, 1);
}

TEST_F(ThreadCountTest, BoxOverlaps) {
  const at::Tensor a = random_boxes(2000), b = random_boxes(64);
  ASSERT_GT((ops::boxes_iou_bev(a, b) > 0).sum().item<int64_t>(), 500);  // the geometry runs, not only the rejections
  expect_same_on_any_thread_count([&] { return ops::boxes_iou_bev(a, b); }, "boxes_iou_bev");
  expect_same_on_any_thread_count([&] { return ops::boxes_iou_3d(a, b); }, "boxes_iou_3d");
  expect_same_on_any_thread_count([&] { return ops::boxes_iou_bev_nearest(a, b); }, "boxes_iou_bev_nearest");
}

TEST_F(ThreadCountTest, PointsInBoxes) {
  const at::Tensor points = at::rand({30000, 3}, at::kDouble) * at::tensor({40.0, 40.0, 2.0}, at::kDouble);
  const at::Tensor boxes = random_boxes(40);
  ASSERT_GT(ops::points_in_boxes_mask(points, boxes).sum().item<int64_t>(), 1000);
  expect_same_on_any_thread_count([&] { return ops::points_in_boxes_mask(points, boxes); }, "points_in_boxes_mask");
  expect_same_on_any_thread_count([&] { return ops::points_in_boxes_index(points, boxes); }, "points_in_boxes_index");
}

TEST_F(ThreadCountTest, BallQueryAndGrouping) {
  // Two frames of points, queries in each; the balls find some points and miss others.
  const at::Tensor xyz = at::rand({6000, 3}) * 20;
  const at::Tensor new_xyz = at::rand({1200, 3}) * 20;
  const at::Tensor xyz_cnt = at::tensor({2500, 3500}, at::kInt), new_cnt = at::tensor({500, 700}, at::kInt);
  const at::Tensor idx = ops::ball_query(xyz, xyz_cnt, new_xyz, new_cnt, 0.8, 16);
  ASSERT_GT((idx >= 0).sum().item<int64_t>(), 1000);
  ASSERT_GT((idx.select(1, 0) < 0).sum().item<int64_t>(), 0);
  expect_same_on_any_thread_count([&] { return ops::ball_query(xyz, xyz_cnt, new_xyz, new_cnt, 0.8, 16); },
                                  "ball_query");
  const at::Tensor features = at::randn({6000, 8});
  expect_same_on_any_thread_count([&] { return ops::group_points(features, idx); }, "group_points");
}

TEST_F(ThreadCountTest, FurthestPointSampling) {
  const at::Tensor clouds = at::rand({4, 3000, 3}) * 30;  // the kernel splits over the clouds
  expect_same_on_any_thread_count([&] { return ops::furthest_point_sample(clouds, 256); }, "furthest_point_sample");
}

}  // namespace
}  // namespace stal3d::test
