// Rotated BEV / 3-D / nearest IoU against analytic cases and a brute-force grid estimate.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <random>

#include "box_test_utils.h"
#include "stal3d/ops/iou3d.h"
#include "support.h"

namespace stal3d::test {
namespace {

using ops::boxes_iou_3d;
using ops::boxes_iou_bev;
using ops::boxes_iou_bev_nearest;

double iou_bev(std::array<double, 7> a, std::array<double, 7> b, at::ScalarType t = at::kDouble) {
  return boxes_iou_bev(boxes_of({a}, t), boxes_of({b}, t)).item<double>();
}

double iou_3d(std::array<double, 7> a, std::array<double, 7> b) {
  return boxes_iou_3d(boxes_of({a}, at::kDouble), boxes_of({b}, at::kDouble)).item<double>();
}

class IouTest : public SeededTest {};

TEST_F(IouTest, IdenticalBoxesHaveIouOne) {
  EXPECT_NEAR(iou_bev({10, -3, 0.5, 4, 2, 1.5, 0.7}, {10, -3, 0.5, 4, 2, 1.5, 0.7}), 1.0, 1e-9);
  EXPECT_NEAR(iou_3d({10, -3, 0.5, 4, 2, 1.5, 0.7}, {10, -3, 0.5, 4, 2, 1.5, 0.7}), 1.0, 1e-9);
  EXPECT_NEAR(iou_bev({60, 30, 0, 3.9, 1.6, 1.5, -2.9}, {60, 30, 0, 3.9, 1.6, 1.5, -2.9}, at::kFloat),
              1.0, 1e-5);
}

TEST_F(IouTest, DisjointBoxesHaveIouZero) {
  EXPECT_EQ(iou_bev({0, 0, 0, 2, 2, 2, 0}, {5, 0, 0, 2, 2, 2, 0.3}), 0.0);
  // Circumscribed circles overlap but the rectangles do not (separating axis along a's x).
  EXPECT_EQ(iou_bev({0, 0, 0, 4, 0.5, 1, 0}, {0, 1.2, 0, 4, 0.5, 1, 0}), 0.0);
  // Touching edges share no area.
  EXPECT_EQ(iou_bev({0, 0, 0, 2, 2, 2, 0}, {2, 0, 0, 2, 2, 2, 0}), 0.0);
}

TEST_F(IouTest, SquareTurnedByQuarterTurnIsTheSameSquare) {
  EXPECT_NEAR(iou_bev({1, 2, 0, 2, 2, 1, 0}, {1, 2, 0, 2, 2, 1, kPi / 2}), 1.0, 1e-9);
  EXPECT_NEAR(iou_bev({1, 2, 0, 2, 2, 1, 0.3}, {1, 2, 0, 2, 2, 1, 0.3 + kPi}), 1.0, 1e-9);
}

TEST_F(IouTest, AnalyticPartialOverlaps) {
  // Shifted by half a side: overlap 2, union 6.
  EXPECT_NEAR(iou_bev({0, 0, 0, 2, 2, 1, 0}, {1, 0, 0, 2, 2, 1, 0}), 1.0 / 3.0, 1e-9);
  // The reference values that OpenPCDet and mmcv both print for a 4 x 2 box:
  // offset by 1 m -> 0.6, turned by 90 deg -> 1/3, by 45 deg -> 0.5174.
  EXPECT_NEAR(iou_bev({0, 0, 0, 4, 2, 1, 0}, {1, 0, 0, 4, 2, 1, 0}), 0.6, 1e-9);
  EXPECT_NEAR(iou_bev({0, 0, 0, 4, 2, 1, 0}, {0, 0, 0, 4, 2, 1, kPi / 2}), 1.0 / 3.0, 1e-9);
  EXPECT_NEAR(iou_bev({0, 0, 0, 4, 2, 1, 0}, {0, 0, 0, 4, 2, 1, kPi / 4}), 0.5174, 1e-4);
  // A side-2 square over itself turned by 45 deg: a regular octagon of area 8 (sqrt 2 - 1),
  // union 8 - 8 (sqrt 2 - 1), IoU exactly 1 / sqrt 2.
  EXPECT_NEAR(iou_bev({0, 0, 0, 2, 2, 1, 0}, {0, 0, 0, 2, 2, 1, kPi / 4}), 1.0 / std::sqrt(2.0), 1e-9);
}

TEST_F(IouTest, ContainmentGivesTheAreaRatio) {
  EXPECT_NEAR(iou_bev({0, 0, 0, 4, 4, 1, 0}, {0.5, -0.3, 0, 1, 2, 1, 0.4}), 2.0 / 16.0, 1e-9);
  EXPECT_NEAR(iou_bev({0.5, -0.3, 0, 1, 2, 1, 0.4}, {0, 0, 0, 4, 4, 1, 0}), 2.0 / 16.0, 1e-9);
}

TEST_F(IouTest, ThreeDimensionalOverlapUsesTheZInterval) {
  // Same footprint, shifted by half the height: overlap A h/2 over union 2 A h - A h/2.
  EXPECT_NEAR(iou_3d({0, 0, 0, 4, 2, 2, 0.2}, {0, 0, 1, 4, 2, 2, 0.2}), 1.0 / 3.0, 1e-9);
  // Stacked boxes touch but do not overlap.
  EXPECT_EQ(iou_3d({0, 0, 0, 4, 2, 2, 0}, {0, 0, 2, 4, 2, 2, 0}), 0.0);
  // Half-side shift in x and half-height shift in z: (2*2*1) / (8 + 8 - 4).
  EXPECT_NEAR(iou_3d({0, 0, 0, 2, 2, 2, 0}, {1, 0, 1, 2, 2, 2, 0}), 2.0 / 14.0, 1e-9);
  // A flat box inside a tall one.
  EXPECT_NEAR(iou_3d({0, 0, 0, 2, 2, 4, 0}, {0, 0, 0.5, 2, 2, 1, 0}), 0.25, 1e-9);
}

TEST_F(IouTest, SymmetricAndInvariantUnderACommonRigidMotion) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> a, b, a2, b2;
  for (int i = 0; i < 200; ++i) {
    const double ax = 20 * u(rng), ay = 20 * u(rng);
    const std::array<double, 7> p{ax, ay, u(rng), 1 + 2 * std::fabs(u(rng)), 0.5 + std::fabs(u(rng)), 1.5, kPi * u(rng)};
    const std::array<double, 7> q{ax + u(rng), ay + u(rng), u(rng), 1 + 2 * std::fabs(u(rng)), 0.5 + std::fabs(u(rng)), 1.5, kPi * u(rng)};
    a.insert(a.end(), p.begin(), p.end());
    b.insert(b.end(), q.begin(), q.end());
    // The same pair moved by a rotation about the origin and a translation.
    const double r = 0.9, c = std::cos(r), s = std::sin(r), tx = 31.0, ty = -17.0;
    for (const auto* box : {&p, &q}) {
      std::array<double, 7> m = *box;
      m[0] = c * (*box)[0] - s * (*box)[1] + tx;
      m[1] = s * (*box)[0] + c * (*box)[1] + ty;
      m[6] += r;
      auto& dst = box == &p ? a2 : b2;
      dst.insert(dst.end(), m.begin(), m.end());
    }
  }
  auto t = [](const std::vector<double>& v) { return at::tensor(v, at::kDouble).reshape({-1, 7}); };
  const at::Tensor ab = boxes_iou_bev(t(a), t(b));
  EXPECT_TRUE(at::allclose(ab, boxes_iou_bev(t(b), t(a)).t(), 0, 1e-12));
  EXPECT_TRUE(at::allclose(ab, boxes_iou_bev(t(a2), t(b2)), 0, 1e-9));
  const at::Tensor ab3 = boxes_iou_3d(t(a), t(b));
  EXPECT_TRUE(at::allclose(ab3, boxes_iou_3d(t(b), t(a)).t(), 0, 1e-12));
  EXPECT_TRUE(at::allclose(ab3, boxes_iou_3d(t(a2), t(b2)), 0, 1e-9));
  EXPECT_TRUE((ab3 <= ab + 1e-12).all().item<bool>()) << "3-D IoU of equal-height boxes above BEV IoU";
  EXPECT_GT((ab > 0).sum().item<int64_t>(), 100) << "the random pairs should mostly overlap";
}

TEST_F(IouTest, MatchesBruteForceGridEstimateOnRandomPairs) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  int overlapping = 0;
  for (int i = 0; i < 300; ++i) {
    const double a[7] = {70 * u(rng), 80 * u(rng) - 40, 0, 1 + 4 * u(rng), 0.5 + 2 * u(rng), 1.5,
                         2 * kPi * u(rng) - kPi};
    const double b[7] = {a[0] + 3 * u(rng) - 1.5, a[1] + 3 * u(rng) - 1.5, 0, 1 + 4 * u(rng),
                         0.5 + 2 * u(rng), 1.5, 2 * kPi * u(rng) - kPi};
    const double expected = brute_force_iou_bev(a, b, 400);
    const double got = iou_bev({a[0], a[1], a[2], a[3], a[4], a[5], a[6]},
                               {b[0], b[1], b[2], b[3], b[4], b[5], b[6]});
    ASSERT_NEAR(got, expected, 1e-2) << "pair " << i;
    const double got32 = iou_bev({a[0], a[1], a[2], a[3], a[4], a[5], a[6]},
                                 {b[0], b[1], b[2], b[3], b[4], b[5], b[6]}, at::kFloat);
    ASSERT_NEAR(got32, got, 1e-5) << "float32 drifts from float64 on pair " << i;
    overlapping += expected > 0.05;
  }
  EXPECT_GT(overlapping, 150);
}

TEST_F(IouTest, MatrixShapesAndEmptyInputs) {
  const at::Tensor a = boxes_of({{0, 0, 0, 2, 2, 2, 0}, {1, 0, 0, 2, 2, 2, 0}, {9, 9, 0, 1, 1, 1, 0}});
  const at::Tensor b = boxes_of({{0, 0, 0, 2, 2, 2, 0}, {1, 0, 0, 2, 2, 2, 0}});
  const at::Tensor m = boxes_iou_bev(a, b);
  ASSERT_EQ(m.sizes(), (at::IntArrayRef{3, 2}));
  EXPECT_EQ(m.scalar_type(), at::kFloat);
  EXPECT_NEAR(m[0][1].item<double>(), 1.0 / 3.0, 1e-6);
  EXPECT_NEAR(m[1][0].item<double>(), 1.0 / 3.0, 1e-6);
  EXPECT_EQ(m[2][0].item<double>(), 0.0);
  const at::Tensor none = at::zeros({0, 7});
  EXPECT_EQ(boxes_iou_bev(none, b).sizes(), (at::IntArrayRef{0, 2}));
  EXPECT_EQ(boxes_iou_3d(a, none).sizes(), (at::IntArrayRef{3, 0}));
  EXPECT_EQ(boxes_iou_bev_nearest(none, none).sizes(), (at::IntArrayRef{0, 0}));
  // Non-contiguous input (a column slice of a wider tensor) gives the same result.
  const at::Tensor wide = at::cat({a, at::ones({3, 2})}, 1);
  EXPECT_TRUE(at::equal(boxes_iou_bev(wide.narrow(1, 0, 7), b), m));
}

TEST_F(IouTest, ZeroSizedBoxesHaveIouZero) {
  EXPECT_EQ(iou_bev({0, 0, 0, 0, 2, 1, 0}, {0, 0, 0, 2, 2, 1, 0}), 0.0);
  EXPECT_EQ(iou_3d({0, 0, 0, 2, 2, 0, 0}, {0, 0, 0, 2, 2, 1, 0}), 0.0);
}

TEST_F(IouTest, NearestIouSnapsHeadingsToAxes) {
  auto nearest = [](std::array<double, 7> a, std::array<double, 7> b) {
    return boxes_iou_bev_nearest(boxes_of({a}, at::kDouble), boxes_of({b}, at::kDouble)).item<double>();
  };
  // 4 x 2 turned by ~90 deg is the axis-aligned 2 x 4 box.
  EXPECT_NEAR(nearest({0, 0, 0, 4, 2, 1, kPi / 2}, {0, 0, 0, 2, 4, 1, 0}), 1.0, 1e-12);
  EXPECT_NEAR(nearest({0, 0, 0, 4, 2, 1, -kPi / 2 + 0.1}, {0, 0, 0, 2, 4, 1, 0}), 1.0, 1e-12);
  // Below 45 deg the box keeps its axes; heading pi counts as 0.
  EXPECT_NEAR(nearest({0, 0, 0, 4, 2, 1, kPi / 4 - 0.01}, {0, 0, 0, 4, 2, 1, 0}), 1.0, 1e-12);
  EXPECT_NEAR(nearest({0, 0, 0, 4, 2, 1, kPi}, {0, 0, 0, 4, 2, 1, 0}), 1.0, 1e-12);
  // At 45 deg exactly it swaps (|limit_period| < pi/4 keeps, otherwise swaps).
  EXPECT_NEAR(nearest({0, 0, 0, 4, 2, 1, kPi / 4}, {0, 0, 0, 2, 4, 1, 0}), 1.0, 1e-12);
  // Axis-aligned half overlap: 4x2 boxes shifted by 2 in x -> 4 / 12.
  EXPECT_NEAR(nearest({0, 0, 0, 4, 2, 1, 0}, {2, 0, 0, 4, 2, 1, 0}), 1.0 / 3.0, 1e-12);
  // Rotated 4x2 vs 4x2: nearest IoU ignores the 30 deg turn, rotated IoU does not.
  EXPECT_NEAR(nearest({0, 0, 0, 4, 2, 1, 0.5}, {0, 0, 0, 4, 2, 1, 0}), 1.0, 1e-12);
  EXPECT_LT(iou_bev({0, 0, 0, 4, 2, 1, 0.5}, {0, 0, 0, 4, 2, 1, 0}), 0.9);
}

TEST_F(IouTest, BadInputGivesClearErrors) {
  const at::Tensor ok = boxes_of({{0, 0, 0, 1, 1, 1, 0}});
  STAL3D_EXPECT_THROWS_WITH(boxes_iou_bev(at::zeros({7}), ok), "boxes_a must be a 2-D tensor");
  STAL3D_EXPECT_THROWS_WITH(boxes_iou_bev(ok, at::zeros({2, 5})), "boxes_b must have 7 columns");
  STAL3D_EXPECT_THROWS_WITH(boxes_iou_3d(ok, boxes_of({{0, 0, 0, 1, -1, 1, 0}})),
                            "non-negative sizes");
  STAL3D_EXPECT_THROWS_WITH(boxes_iou_bev(boxes_of({{0, NAN, 0, 1, 1, 1, 0}}), ok), "must be finite");
  STAL3D_EXPECT_THROWS_WITH(boxes_iou_bev(ok, ok.to(at::kDouble)), "same dtype");
  STAL3D_EXPECT_THROWS_WITH(boxes_iou_bev_nearest(ok.to(at::kInt), ok.to(at::kInt)),
                            "float32 or float64");
}

}  // namespace
}  // namespace stal3d::test
