// Rotated NMS against a naive O(N^2) greedy reference built on the IoU matrix.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "box_test_utils.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/ops/nms.h"
#include "support.h"

namespace stal3d::test {
namespace {

using ops::nms_rotated;

// The textbook algorithm: rank by score (stable), walk the ranking, keep a box unless an earlier
// kept box overlaps it by more than the threshold, suppress everything it overlaps.
std::vector<int64_t> naive_nms(const at::Tensor& boxes, const at::Tensor& scores, double thr,
                               int64_t pre, int64_t post) {
  const int64_t n = boxes.size(0);
  std::vector<int64_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  const auto s = scores.to(at::kDouble);
  std::stable_sort(order.begin(), order.end(), [&](int64_t i, int64_t j) {
    return s[i].item<double>() > s[j].item<double>();
  });
  if (pre > 0 && pre < n) order.resize(pre);
  const at::Tensor iou = ops::boxes_iou_bev(boxes, boxes).to(at::kDouble);
  const double* m = iou.data_ptr<double>();
  std::vector<bool> suppressed(n, false);
  std::vector<int64_t> keep;
  for (size_t a = 0; a < order.size(); ++a) {
    const int64_t i = order[a];
    if (suppressed[i]) continue;
    keep.push_back(i);
    for (size_t b = a + 1; b < order.size(); ++b)
      if (m[i * n + order[b]] > thr) suppressed[order[b]] = true;
  }
  if (post > 0 && static_cast<int64_t>(keep.size()) > post) keep.resize(post);
  return keep;
}

std::vector<int64_t> to_vector(const at::Tensor& t) {
  const at::Tensor c = t.contiguous();
  return {c.data_ptr<int64_t>(), c.data_ptr<int64_t>() + c.numel()};
}

at::Tensor clustered_boxes(int64_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> v;
  for (int64_t i = 0; i < n; ++i) {
    const int c = static_cast<int>(u(rng) * 6);
    v.insert(v.end(), {10.0 * c + g(rng), 5.0 * (c % 3) + g(rng), 0.0, 1 + 3 * u(rng),
                       0.5 + 1.5 * u(rng), 1.5, kPi * (2 * u(rng) - 1)});
  }
  return at::tensor(v, at::kDouble).reshape({n, 7}).to(at::kFloat);
}

class NmsTest : public SeededTest {};

TEST_F(NmsTest, MatchesNaiveReferenceOnRandomSets) {
  for (unsigned seed = 0; seed < 8; ++seed) {
    const at::Tensor boxes = clustered_boxes(300, seed);
    const at::Tensor scores = at::rand({300});
    for (const double thr : {0.1, 0.3, 0.5, 0.7}) {
      const auto got = to_vector(nms_rotated(boxes, scores, thr));
      EXPECT_EQ(got, naive_nms(boxes, scores, thr, -1, -1)) << "seed " << seed << " thr " << thr;
      EXPECT_LT(got.size(), 300u);
    }
  }
}

TEST_F(NmsTest, PreAndPostMaxSizes) {
  const at::Tensor boxes = clustered_boxes(400, 3);
  const at::Tensor scores = at::rand({400});
  for (const auto& [pre, post] : std::vector<std::pair<int64_t, int64_t>>{{100, -1}, {-1, 5}, {50, 10}, {1, 1}, {1000, 1000}}) {
    const auto got = to_vector(nms_rotated(boxes, scores, 0.2, pre, post));
    EXPECT_EQ(got, naive_nms(boxes, scores, 0.2, pre, post)) << "pre " << pre << " post " << post;
    if (post > 0) {
      EXPECT_LE(static_cast<int64_t>(got.size()), post);
    }
  }
}

TEST_F(NmsTest, TiesKeepInputOrder) {
  // Three identical boxes with equal scores: the first index wins.
  const at::Tensor boxes = boxes_of({{0, 0, 0, 2, 2, 1, 0}, {0, 0, 0, 2, 2, 1, 0}, {0, 0, 0, 2, 2, 1, 0}});
  EXPECT_EQ(to_vector(nms_rotated(boxes, at::full({3}, 0.5), 0.5)), (std::vector<int64_t>{0}));
  // Equal scores on disjoint boxes: all kept, in index order.
  const at::Tensor apart = boxes_of({{0, 0, 0, 1, 1, 1, 0}, {5, 0, 0, 1, 1, 1, 0}, {9, 0, 0, 1, 1, 1, 0}});
  EXPECT_EQ(to_vector(nms_rotated(apart, at::full({3}, 0.5), 0.5)), (std::vector<int64_t>{0, 1, 2}));
}

TEST_F(NmsTest, ThresholdsAreStrict) {
  // IoU of these two is exactly 1/3.
  const at::Tensor boxes = boxes_of({{0, 0, 0, 2, 2, 1, 0}, {1, 0, 0, 2, 2, 1, 0}}, at::kDouble);
  const at::Tensor scores = at::tensor({0.9, 0.8}, at::kDouble);
  EXPECT_EQ(nms_rotated(boxes, scores, 1.0 / 3.0 + 1e-9).numel(), 2);
  EXPECT_EQ(nms_rotated(boxes, scores, 1.0 / 3.0 - 1e-9).numel(), 1);
  // Threshold 1 never suppresses (IoU > 1 is impossible), even identical boxes.
  const at::Tensor same = boxes_of({{0, 0, 0, 2, 2, 1, 0}, {0, 0, 0, 2, 2, 1, 0}});
  EXPECT_EQ(nms_rotated(same, at::tensor({0.3f, 0.4f}), 1.0).numel(), 2);
  // Threshold 0 suppresses any overlap but keeps boxes that merely touch.
  const at::Tensor touch = boxes_of({{0, 0, 0, 2, 2, 1, 0}, {2, 0, 0, 2, 2, 1, 0}, {0.1, 0, 0, 2, 2, 1, 0}});
  EXPECT_EQ(to_vector(nms_rotated(touch, at::tensor({0.9f, 0.8f, 0.7f}), 0.0)),
            (std::vector<int64_t>{0, 1}));
}

TEST_F(NmsTest, EmptyAndBadInput) {
  EXPECT_EQ(nms_rotated(at::zeros({0, 7}), at::zeros({0}), 0.5).numel(), 0);
  EXPECT_EQ(nms_rotated(at::zeros({0, 7}), at::zeros({0}), 0.5).scalar_type(), at::kLong);
  const at::Tensor b = boxes_of({{0, 0, 0, 1, 1, 1, 0}});
  STAL3D_EXPECT_THROWS_WITH(nms_rotated(b, at::zeros({2}), 0.5), "scores has 2 entries");
  STAL3D_EXPECT_THROWS_WITH(nms_rotated(b, at::full({1}, NAN), 0.5), "scores must be finite");
  STAL3D_EXPECT_THROWS_WITH(nms_rotated(b.narrow(1, 0, 6), at::zeros({1}), 0.5), "must have 7 columns");
  STAL3D_EXPECT_THROWS_WITH(nms_rotated(b, at::zeros({1}), NAN), "iou_threshold must be finite");
}

}  // namespace
}  // namespace stal3d::test
