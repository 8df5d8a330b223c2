// The point ops of PointNet++ set abstraction (furthest point sampling, ball query, grouping)
// against brute-force references written here, analytic cases and boundary semantics.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>
#include <torch/autograd.h>

#include <vector>

#include "stal3d/ops/ball_query.h"
#include "stal3d/ops/group_points.h"
#include "stal3d/ops/point_sampling.h"
#include "support.h"

namespace stal3d::test {
namespace {

using ops::ball_query;
using ops::furthest_point_sample;
using ops::group_points;

class PointOpsTest : public SeededTest {};

double squared_distance(const double* a, const double* b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return dx * dx + dy * dy + dz * dz;
}

TEST_F(PointOpsTest, FurthestPointSampleOnALine) {
  // x = 0..9: from 0 the furthest is 9, then 4 and 5 tie at distance 4 (lowest index wins), then
  // 2, 6 and 7 tie at 2 (2 wins), then 6 and 7 still tie (6 wins).
  const at::Tensor xyz = at::zeros({1, 10, 3}, at::kDouble);
  xyz.select(2, 0).copy_(at::arange(10, at::kDouble).unsqueeze(0));
  const at::Tensor idx = furthest_point_sample(xyz, 5);
  ASSERT_EQ(idx.sizes(), (at::IntArrayRef{1, 5}));
  const std::vector<int64_t> expected{0, 9, 4, 2, 6};
  for (int k = 0; k < 5; ++k) EXPECT_EQ(idx[0][k].item<int64_t>(), expected[k]) << "pick " << k;
}

TEST_F(PointOpsTest, FurthestPointSampleMatchesBruteForce) {
  const int64_t b = 3, n = 700, npoint = 120;
  const at::Tensor xyz = at::randn({b, n, 3}, at::kDouble) * 10;
  const at::Tensor idx = furthest_point_sample(xyz, npoint);
  const at::Tensor xyz_float_idx = furthest_point_sample(xyz.to(at::kFloat), npoint);
  const double* p = xyz.data_ptr<double>();
  const auto picks = idx.accessor<int64_t, 2>();
  for (int64_t c = 0; c < b; ++c) {
    const double* cloud = p + c * n * 3;
    std::vector<bool> picked(n, false);
    EXPECT_EQ(picks[c][0], 0);
    picked[0] = true;
    for (int64_t k = 1; k < npoint; ++k) {
      // The brute force: each point's distance to its nearest earlier pick, then the first maximum.
      int64_t best = -1;
      double best_d = -1;
      for (int64_t i = 0; i < n; ++i) {
        double nearest = 1e300;
        for (int64_t j = 0; j < k; ++j) nearest = std::min(nearest, squared_distance(cloud + 3 * i, cloud + 3 * picks[c][j]));
        if (nearest > best_d) best_d = nearest, best = i;
      }
      const int64_t got = picks[c][k];
      ASSERT_EQ(got, best) << "cloud " << c << " pick " << k;
      EXPECT_FALSE(picked[got]);
      picked[got] = true;
    }
  }
  // Random points have no ties, so float32 picks the same points.
  EXPECT_TRUE(at::equal(idx, xyz_float_idx));
}

TEST_F(PointOpsTest, FurthestPointSampleEdgesAndErrors) {
  const at::Tensor xyz = at::randn({2, 4, 3});
  const at::Tensor all = furthest_point_sample(xyz, 4);
  EXPECT_TRUE(at::equal(std::get<0>(all.sort(1)), at::arange(4, at::kLong).expand({2, 4})));
  EXPECT_EQ(furthest_point_sample(xyz, 0).sizes(), (at::IntArrayRef{2, 0}));
  STAL3D_EXPECT_THROWS_WITH(furthest_point_sample(xyz, 5), "npoint must be in [0, N = 4]");
  STAL3D_EXPECT_THROWS_WITH(furthest_point_sample(at::randn({4, 3}), 2), "3-D tensor");
  STAL3D_EXPECT_THROWS_WITH(furthest_point_sample(at::randn({1, 4, 2}), 2), "3 columns");
  const at::Tensor bad = xyz.clone();
  bad[1][2][0] = std::numeric_limits<float>::quiet_NaN();
  STAL3D_EXPECT_THROWS_WITH(furthest_point_sample(bad, 2), "finite");
}

// Brute-force ball query over stacked frames, written from the contract.
std::vector<std::vector<int64_t>> reference_ball_query(const at::Tensor& xyz, const std::vector<int64_t>& n_cnt,
                                                       const at::Tensor& q, const std::vector<int64_t>& m_cnt,
                                                       double radius, int64_t nsample) {
  std::vector<std::vector<int64_t>> out;
  int64_t p0 = 0, q0 = 0;
  for (size_t f = 0; f < n_cnt.size(); ++f) {
    for (int64_t j = q0; j < q0 + m_cnt[f]; ++j) {
      std::vector<int64_t> found;
      for (int64_t i = p0; i < p0 + n_cnt[f]; ++i) {
        if (squared_distance(xyz[i].data_ptr<double>(), q[j].data_ptr<double>()) < radius * radius) found.push_back(i);
      }
      if (found.size() > static_cast<size_t>(nsample)) found.resize(nsample);
      std::vector<int64_t> slots(nsample, found.empty() ? -1 : found[0]);
      for (size_t s = 0; s < found.size(); ++s) slots[s] = found[s];
      out.push_back(slots);
    }
    p0 += n_cnt[f];
    q0 += m_cnt[f];
  }
  return out;
}

TEST_F(PointOpsTest, BallQueryMatchesBruteForceAcrossFrames) {
  const std::vector<int64_t> n_cnt{300, 0, 500}, m_cnt{40, 5, 60};
  const at::Tensor xyz = at::rand({800, 3}, at::kDouble) * 4;
  // Queries near points and far from all (empty balls); frame 1 has queries but no points.
  const at::Tensor q = at::cat({xyz.index_select(0, at::randint(800, {90}, at::kLong)) + 0.1,
                                at::full({15, 3}, 50.0, at::kDouble)})
                           .index_select(0, at::randperm(105, at::kLong));
  const at::Tensor n_t = at::tensor(n_cnt, at::kLong).to(at::kInt), m_t = at::tensor(m_cnt, at::kLong);
  for (const int64_t nsample : {1, 8, 64}) {
    const at::Tensor idx = ball_query(xyz, n_t, q, m_t, 1.0, nsample);
    const auto expected = reference_ball_query(xyz, n_cnt, q, m_cnt, 1.0, nsample);
    ASSERT_EQ(idx.sizes(), (at::IntArrayRef{105, nsample}));
    int64_t full = 0, empty = 0;
    for (int64_t j = 0; j < 105; ++j) {
      for (int64_t s = 0; s < nsample; ++s) ASSERT_EQ(idx[j][s].item<int64_t>(), expected[j][s]) << j << "/" << s;
      full += expected[j].back() != expected[j][0];
      empty += expected[j][0] < 0;
    }
    EXPECT_GT(empty, 5);  // the far queries and those of the empty frame
    if (nsample == 8) {
      EXPECT_GT(full, 10);
    }
  }
}

// Large frames go through the kernel's grid (cells >= the radius, coarsened when the frame is wide):
// a wide sparse frame with dense clusters, queries outside its bounding box, and points exactly one
// radius from a query (outside: the radius is strict), against the brute force.
TEST_F(PointOpsTest, BallQueryGridMatchesBruteForceOnWideFrames) {
  const at::Tensor spread =
      at::rand({1500, 3}, at::kDouble) * at::tensor(std::vector<double>{400, 400, 4}, at::kDouble);
  const at::Tensor cluster = at::rand({1500, 3}, at::kDouble) * 2 + 10;
  at::Tensor xyz = at::cat({spread, cluster, at::rand({700, 3}, at::kDouble) * 3});
  // Exactly 0.5 from the query at (20, 20, 1) along each axis.
  xyz[0] = at::tensor(std::vector<double>{20.5, 20, 1}, at::kDouble);
  xyz[1] = at::tensor(std::vector<double>{20, 19.5, 1}, at::kDouble);
  xyz[2] = at::tensor(std::vector<double>{20, 20, 1.5}, at::kDouble);
  const std::vector<int64_t> n_cnt{3000, 700}, m_cnt{70, 30};
  const at::Tensor exact_query = at::tensor(std::vector<double>{20, 20, 1}, at::kDouble).view({1, 3});
  const at::Tensor q = at::cat({cluster.index_select(0, at::randint(1500, {40}, at::kLong)) + 0.05,
                                spread.index_select(0, at::randint(1500, {20}, at::kLong)),
                                at::full({9, 3}, -30.0, at::kDouble), exact_query, at::rand({30, 3}, at::kDouble) * 3});
  const at::Tensor n_t = at::tensor(n_cnt, at::kLong), m_t = at::tensor(m_cnt, at::kLong);
  for (const double radius : {0.5, 0.8}) {
    for (const int64_t nsample : {1, 16, 256}) {
      const at::Tensor idx = ball_query(xyz, n_t, q, m_t, radius, nsample);
      const auto expected = reference_ball_query(xyz, n_cnt, q, m_cnt, radius, nsample);
      for (int64_t j = 0; j < 100; ++j)
        for (int64_t s = 0; s < nsample; ++s) ASSERT_EQ(idx[j][s].item<int64_t>(), expected[j][s]) << j << "/" << s;
    }
  }
  EXPECT_EQ(ball_query(xyz, n_t, q, m_t, 0.5, 4)[69][0].item<int64_t>(), -1) << "the three points one radius away";
}

TEST_F(PointOpsTest, BallQueryRadiusIsStrictAndSlotsRepeatTheFirst) {
  // Distances 1 (excluded at radius 1), 0.75 and 0.5 (inside), in that point order.
  const at::Tensor xyz = at::tensor({1.0, 0.0, 0.0, 0.0, 0.75, 0.0, 0.0, 0.0, -0.5}, at::kDouble).reshape({3, 3});
  const at::Tensor q = at::zeros({1, 3}, at::kDouble);
  const at::Tensor cnt = at::tensor({3}, at::kInt), qcnt = at::tensor({1}, at::kInt);
  const at::Tensor idx = ball_query(xyz, cnt, q, qcnt, 1.0, 4);
  EXPECT_TRUE(at::equal(idx[0], at::tensor({1, 2, 1, 1}, at::kLong)));
  EXPECT_TRUE(at::equal(ball_query(xyz, cnt, q, qcnt, 0.5, 2)[0], at::tensor({-1, -1}, at::kLong)));
  EXPECT_TRUE(at::equal(ball_query(xyz, cnt, q, qcnt, 1.0 + 1e-9, 2)[0], at::tensor({0, 1}, at::kLong)));
}

TEST_F(PointOpsTest, BallQueryErrors) {
  const at::Tensor xyz = at::rand({10, 3}), q = at::rand({2, 3});
  const at::Tensor c10 = at::tensor({10}, at::kInt), c2 = at::tensor({2}, at::kInt);
  STAL3D_EXPECT_THROWS_WITH(ball_query(xyz, at::tensor({9}, at::kInt), q, c2, 1.0, 4), "xyz_batch_cnt sums to 9");
  STAL3D_EXPECT_THROWS_WITH(ball_query(xyz, c10, q, at::tensor({1, 1}, at::kInt), 1.0, 4), "has 1 frames");
  STAL3D_EXPECT_THROWS_WITH(ball_query(xyz, c10, q, c2, 0.0, 4), "radius must be finite and > 0");
  STAL3D_EXPECT_THROWS_WITH(ball_query(xyz, c10, q, c2, 1.0, 0), "nsample must be > 0");
  STAL3D_EXPECT_THROWS_WITH(ball_query(xyz, at::tensor({12, -2}, at::kInt), q, at::tensor({1, 1}, at::kInt), 1.0, 4),
                            "must be >= 0");
  STAL3D_EXPECT_THROWS_WITH(ball_query(xyz, at::tensor({10.0}), q, c2, 1.0, 4), "int32 or int64");
  STAL3D_EXPECT_THROWS_WITH(ball_query(xyz, c10, q.to(at::kDouble), c2, 1.0, 4), "same dtype");
}

// The dense equivalent: a zero row appended for the empty slots, then index_select.
at::Tensor dense_group(const at::Tensor& features, const at::Tensor& idx) {
  const at::Tensor padded = at::cat({features, at::zeros({1, features.size(1)}, features.options())});
  const at::Tensor rows = at::where(idx < 0, at::full_like(idx, features.size(0)), idx);
  return padded.index_select(0, rows.flatten()).view({idx.size(0), idx.size(1), features.size(1)}).permute({0, 2, 1});
}

TEST_F(PointOpsTest, GroupPointsMatchesDenseGatherAndItsGradient) {
  const at::Tensor features = at::randn({50, 7}, at::kDouble);
  at::Tensor idx = at::randint(50, {30, 6}, at::kLong);
  idx.index_put_({at::rand({30, 6}) < 0.2}, -1);
  const at::Tensor a = features.clone().requires_grad_(true), b = features.clone().requires_grad_(true);
  const at::Tensor out = group_points(a, idx);
  const at::Tensor ref = dense_group(b, idx);
  ASSERT_EQ(out.sizes(), (at::IntArrayRef{30, 7, 6}));
  EXPECT_TRUE(at::equal(out, ref));
  const at::Tensor w = at::randn({30, 7, 6}, at::kDouble);
  (out * w).sum().backward();
  (ref * w).sum().backward();
  EXPECT_TRUE(at::allclose(a.grad(), b.grad(), 1e-12, 1e-12));
  // Rows nobody gathers get no gradient; an all-empty group gives zeros.
  const at::Tensor used = at::zeros({50}, at::kBool).index_fill_(0, idx.flatten().masked_select(idx.flatten() >= 0), true);
  EXPECT_EQ(a.grad().index({~used}).abs().sum().item<double>(), 0.0);
  EXPECT_EQ(group_points(features, at::full({2, 3}, -1, at::kLong)).abs().sum().item<double>(), 0.0);
}

TEST_F(PointOpsTest, GroupPointsBackwardIsThreadCountIndependent) {
  const at::Tensor grad = at::randn({400, 16, 32});
  const at::Tensor idx = at::randint(-1, 60, {400, 32}, at::kLong);
  const int threads = at::get_num_threads();
  at::set_num_threads(1);
  const at::Tensor one = ops::group_points_backward(grad, idx, 60);
  at::set_num_threads(2);
  const at::Tensor two = ops::group_points_backward(grad, idx, 60);
  at::set_num_threads(threads);
  EXPECT_TRUE(at::equal(one, two));
}

TEST_F(PointOpsTest, GroupPointsErrors) {
  const at::Tensor f = at::randn({5, 3});
  STAL3D_EXPECT_THROWS_WITH(group_points(f, at::tensor({5}, at::kLong).view({1, 1})), "idx must lie in [-1, 5)");
  STAL3D_EXPECT_THROWS_WITH(group_points(f, at::tensor({-2}, at::kLong).view({1, 1})), "got values in [-2, -2]");
  STAL3D_EXPECT_THROWS_WITH(group_points(f, at::zeros({2, 2}, at::kInt)), "idx must be int64");
  STAL3D_EXPECT_THROWS_WITH(group_points(f.view({5, 3, 1}), at::zeros({2, 2}, at::kLong)), "2-D tensor");
  STAL3D_EXPECT_THROWS_WITH(ops::group_points_backward(at::zeros({2, 3, 4}), at::zeros({2, 3}, at::kLong), 5),
                            "must match idx");
}

}  // namespace
}  // namespace stal3d::test
