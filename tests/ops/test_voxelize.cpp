// Voxelization: each first-come rule on hand-built points, a naive map-based reference on random
// clouds, and the counts measured with spconv/OpenPCDet on the real KITTI frame.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <tuple>

#include "stal3d/io/point_cloud_io.h"
#include "stal3d/ops/voxelize.h"
#include "support.h"

namespace stal3d::test {
namespace {

using ops::mean_vfe;
using ops::voxelize;

const std::vector<double> kUnitVoxel{1, 1, 1};
const std::vector<double> kSmallRange{0, 0, 0, 4, 4, 2};  // grid 4 x 4 x 2

at::Tensor pts(std::initializer_list<std::array<float, 4>> rows) {
  std::vector<float> flat;
  for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
  return at::tensor(flat).reshape({static_cast<int64_t>(rows.size()), 4});
}

std::vector<int> coords_of(const at::Tensor& c) {
  const at::Tensor cc = c.contiguous();
  return {cc.data_ptr<int32_t>(), cc.data_ptr<int32_t>() + cc.numel()};
}

class VoxelizeTest : public SeededTest {};

TEST_F(VoxelizeTest, BoundariesFloorAndOutOfRangeDrops) {
  // In order: on the lower corner, just inside the upper x bound, exactly on the upper x bound
  // (dropped), below the range (dropped), z above the range (dropped), an interior point.
  const at::Tensor p = pts({{0, 0, 0, 1},
                            {3.999f, 0.5f, 0.5f, 2},
                            {4, 1, 1, 3},
                            {-0.001f, 1, 1, 4},
                            {1, 1, 2, 5},
                            {2.5f, 3.5f, 1.5f, 6}});
  auto [voxels, coords, num] = voxelize(p, kUnitVoxel, kSmallRange, 5, 100);
  ASSERT_EQ(voxels.size(0), 3);
  EXPECT_EQ(coords_of(coords), (std::vector<int>{0, 0, 0, 0, 0, 3, 1, 3, 2}));  // (z, y, x)
  EXPECT_EQ(coords.scalar_type(), at::kInt);
  EXPECT_EQ(num.scalar_type(), at::kInt);
  EXPECT_TRUE(at::equal(num, at::tensor({1, 1, 1}, at::kInt)));
  EXPECT_EQ(voxels[1][0][3].item<float>(), 2.0f);
  EXPECT_EQ(voxels[2][0][3].item<float>(), 6.0f);
}

TEST_F(VoxelizeTest, VoxelKeepsItsFirstPointsInOrder) {
  const at::Tensor p = pts({{0.1f, 0.1f, 0.1f, 0}, {0.2f, 0.2f, 0.2f, 1}, {3.5f, 3.5f, 0.5f, 100},
                            {0.3f, 0.3f, 0.3f, 2}, {0.4f, 0.4f, 0.4f, 3}, {0.5f, 0.5f, 0.5f, 4}});
  auto [voxels, coords, num] = voxelize(p, kUnitVoxel, kSmallRange, 3, 100);
  ASSERT_EQ(voxels.sizes(), (at::IntArrayRef{2, 3, 4}));
  EXPECT_TRUE(at::equal(num, at::tensor({3, 1}, at::kInt)));
  EXPECT_TRUE(at::equal(voxels[0].select(1, 3), at::tensor({0.f, 1.f, 2.f})));
  // Unused slots are zero.
  EXPECT_TRUE(at::equal(voxels[1][1], at::zeros({4})));
  EXPECT_TRUE(at::equal(voxels[1][2], at::zeros({4})));
}

TEST_F(VoxelizeTest, MaxVoxelsDropsNewVoxelsButExistingOnesStillFill) {
  const at::Tensor p = pts({{0.5f, 0.5f, 0.5f, 0},   // voxel A
                            {1.5f, 0.5f, 0.5f, 1},   // voxel B
                            {2.5f, 0.5f, 0.5f, 2},   // voxel C: over the cap, dropped
                            {0.6f, 0.6f, 0.6f, 3},   // A again: accepted
                            {2.6f, 0.6f, 0.6f, 4},   // C again: still dropped
                            {1.6f, 0.6f, 0.6f, 5}}); // B again: accepted
  auto [voxels, coords, num] = voxelize(p, kUnitVoxel, kSmallRange, 5, 2);
  ASSERT_EQ(voxels.size(0), 2);
  EXPECT_EQ(coords_of(coords), (std::vector<int>{0, 0, 0, 0, 0, 1}));
  EXPECT_TRUE(at::equal(num, at::tensor({2, 2}, at::kInt)));
  EXPECT_TRUE(at::equal(voxels[0].select(1, 3).narrow(0, 0, 2), at::tensor({0.f, 3.f})));
  EXPECT_TRUE(at::equal(voxels[1].select(1, 3).narrow(0, 0, 2), at::tensor({1.f, 5.f})));
}

TEST_F(VoxelizeTest, VoxelIdsFollowFirstAppearanceAndCoordsAreZyx) {
  const at::Tensor p = pts({{3.5f, 0.5f, 1.5f, 0}, {0.5f, 2.5f, 0.5f, 1}, {3.5f, 0.5f, 1.2f, 2}});
  auto [voxels, coords, num] = voxelize(p, kUnitVoxel, kSmallRange, 5, 10);
  EXPECT_EQ(coords_of(coords), (std::vector<int>{1, 0, 3, 0, 2, 0}));
  EXPECT_TRUE(at::equal(num, at::tensor({2, 1}, at::kInt)));
}

// Reference: a std::map from cell to voxel id, literally the rules of spconv's point_to_voxel.
std::tuple<std::vector<std::vector<int64_t>>, std::vector<std::array<int, 3>>> naive_voxelize(
    const at::Tensor& p, const std::vector<double>& vs, const std::vector<double>& r, int64_t maxp,
    int64_t maxv) {
  const int64_t gx = std::llround((r[3] - r[0]) / vs[0]), gy = std::llround((r[4] - r[1]) / vs[1]),
                gz = std::llround((r[5] - r[2]) / vs[2]);
  std::map<std::array<int64_t, 3>, size_t> id;
  std::vector<std::vector<int64_t>> members;
  std::vector<std::array<int, 3>> coords;
  const float* d = p.data_ptr<float>();
  for (int64_t i = 0; i < p.size(0); ++i) {
    const float* q = d + i * p.size(1);
    const int64_t cx = static_cast<int64_t>(std::floor((q[0] - static_cast<float>(r[0])) / static_cast<float>(vs[0])));
    const int64_t cy = static_cast<int64_t>(std::floor((q[1] - static_cast<float>(r[1])) / static_cast<float>(vs[1])));
    const int64_t cz = static_cast<int64_t>(std::floor((q[2] - static_cast<float>(r[2])) / static_cast<float>(vs[2])));
    if (cx < 0 || cx >= gx || cy < 0 || cy >= gy || cz < 0 || cz >= gz) continue;
    auto it = id.find({cz, cy, cx});
    if (it == id.end()) {
      if (static_cast<int64_t>(members.size()) >= maxv) continue;
      it = id.emplace(std::array<int64_t, 3>{cz, cy, cx}, members.size()).first;
      members.emplace_back();
      coords.push_back({static_cast<int>(cz), static_cast<int>(cy), static_cast<int>(cx)});
    }
    if (static_cast<int64_t>(members[it->second].size()) < maxp) members[it->second].push_back(i);
  }
  return {members, coords};
}

void expect_matches_reference(const at::Tensor& p, const std::vector<double>& vs,
                              const std::vector<double>& r, int64_t maxp, int64_t maxv) {
  auto [voxels, coords, num] = voxelize(p, vs, r, maxp, maxv);
  auto [members, ref_coords] = naive_voxelize(p, vs, r, maxp, maxv);
  ASSERT_EQ(voxels.size(0), static_cast<int64_t>(members.size()));
  const auto got = coords_of(coords);
  for (size_t v = 0; v < members.size(); ++v) {
    ASSERT_EQ(got[3 * v], ref_coords[v][0]);
    ASSERT_EQ(got[3 * v + 1], ref_coords[v][1]);
    ASSERT_EQ(got[3 * v + 2], ref_coords[v][2]);
    ASSERT_EQ(num[v].item<int>(), static_cast<int>(members[v].size()));
    for (size_t k = 0; k < members[v].size(); ++k)
      ASSERT_TRUE(at::equal(voxels[v][k], p[members[v][k]])) << "voxel " << v << " slot " << k;
    // The slots no point fills are zero (the kernel writes them itself, it does not zero the tensor).
    for (int64_t k = static_cast<int64_t>(members[v].size()); k < maxp; ++k)
      ASSERT_TRUE(at::equal(voxels[v][k], at::zeros({p.size(1)}, p.options()))) << "voxel " << v << " slot " << k;
  }
}

TEST_F(VoxelizeTest, MatchesNaiveReferenceOnRandomClouds) {
  for (int trial = 0; trial < 4; ++trial) {
    // Points clumped on a coarse lattice so voxels get several points and overflow.
    const at::Tensor base = at::randint(0, 6, {3000, 3}).to(at::kFloat) * 0.3f;
    const at::Tensor p = at::cat({base + at::rand({3000, 3}) * 0.2f - 0.3f, at::rand({3000, 2})}, 1);
    expect_matches_reference(p, {0.25, 0.25, 0.2}, {0, 0, 0, 1.5, 1.5, 1.0}, 4, 1000000);
    expect_matches_reference(p, {0.25, 0.25, 0.2}, {0, 0, 0, 1.5, 1.5, 1.0}, 2, 37);
  }
}

TEST_F(VoxelizeTest, BoundaryPointsInLongCloudsMatchTheReference) {
  // (x, y, z, i) float rows take a 16-wide vector path; its division, floor and range tests must
  // put every point in the cell the scalar rule does. Coordinates are snapped to multiples of the
  // voxel size (exactly on the cell faces, where float rounding decides), pushed a few ulps either
  // way, or placed on and just past the range bounds, in clouds whose lengths are not multiples
  // of 16, so the scalar tail runs too.
  const std::vector<double> vs{0.05, 0.05, 0.1}, r{0, -4, -3, 3.2, 4, 1};
  for (int64_t n : {16, 1000, 4099, 20011}) {
    const at::Tensor cell = at::randint(-2, 90, {n, 3}).to(at::kFloat);
    at::Tensor xyz = cell * at::tensor({0.05f, 0.05f, 0.1f}) + at::tensor({0.0f, -4.0f, -3.0f});
    const at::Tensor nudge = at::randint(-3, 4, {n, 3}).to(at::kFloat);
    xyz = at::nextafter(xyz, xyz + nudge);  // one ulp towards the nudge's sign, or none
    xyz = at::where(at::rand({n, 1}) < 0.1, xyz + nudge * 1e-7f, xyz);
    // A few rows exactly on the range bounds: the lower bound is inside, the upper one outside.
    xyz.index_put_({at::randint(0, n, {n / 20 + 1})}, at::tensor({3.2f, 4.0f, 1.0f}));
    xyz.index_put_({at::randint(0, n, {n / 20 + 1})}, at::tensor({0.0f, -4.0f, -3.0f}));
    const at::Tensor p = at::cat({xyz, at::rand({n, 1})}, 1).contiguous();
    expect_matches_reference(p, vs, r, 3, 1000000);
    expect_matches_reference(p, vs, r, 5, n / 7 + 1);
  }
}

TEST_F(VoxelizeTest, NonFiniteCoordinateInsideAVectorBlockIsReported) {
  at::Tensor p = at::rand({100, 4});
  p[37][1] = NAN;
  STAL3D_EXPECT_THROWS_WITH(voxelize(p, kUnitVoxel, kSmallRange, 5, 10), "NaN or Inf in row 37");
  p[37][1] = 0.5f;
  p[70][2] = -INFINITY;
  STAL3D_EXPECT_THROWS_WITH(voxelize(p, kUnitVoxel, kSmallRange, 5, 10), "NaN or Inf in row 70");
}

TEST_F(VoxelizeTest, RealKittiFrameMatchesSpconvCounts) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  // Counts measured with spconv's Point2Voxel on this frame.
  const at::Tensor p =
      io::load_points_bin(real_data("kitti_object/training/velodyne/000000.bin"), 4);
  ASSERT_EQ(p.size(0), 115384);
  const std::vector<double> vs{0.05, 0.05, 0.1}, r{0, -40, -3, 70.4, 40, 1};
  auto [voxels, coords, num] = voxelize(p, vs, r, 5, 40000);
  EXPECT_EQ(voxels.size(0), 40000);
  EXPECT_EQ(num.sum().item<int64_t>(), 58238);
  auto [v2, c2, n2] = voxelize(p, vs, r, 5, 1000000);
  EXPECT_EQ(v2.size(0), 41281);
  EXPECT_EQ(n2.sum().item<int64_t>(), 61603);
  const at::Tensor x = p.select(1, 0), y = p.select(1, 1);
  const at::Tensor wedge = p.index({(x > 0) & (y.abs() < x)}).contiguous();
  ASSERT_EQ(wedge.size(0), 31591);
  auto [v3, c3, n3] = voxelize(wedge, vs, r, 5, 40000);
  EXPECT_EQ(v3.size(0), 22490);
  EXPECT_EQ(n3.sum().item<int64_t>(), 31426);
  const at::Tensor hist = at::bincount(n3.to(at::kLong), {}, 6);
  EXPECT_TRUE(at::equal(hist.narrow(0, 1, 5), at::tensor({16635, 3601, 1554, 573, 127}, at::kLong)));
  expect_matches_reference(wedge, vs, r, 5, 40000);
}

TEST_F(VoxelizeTest, PartitionedPassMatchesReferenceOnAnyThreadCount) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  // Clouds above 16k points are split into cell partitions processed by separate threads and
  // merged by first appearance; the result must not depend on it, including where the voxel cap
  // falls between partitions.
  const at::Tensor p =
      io::load_points_bin(real_data("kitti_object/training/velodyne/000001.bin"), 4);
  const std::vector<double> vs{0.05, 0.05, 0.1}, r{0, -40, -3, 70.4, 40, 1};
  const int previous = at::get_num_threads();
  // 2 threads: two partitions; 4 and 8: the general merge of more.
  for (int threads : {2, 4, 8}) {
    at::set_num_threads(threads);
    expect_matches_reference(p, vs, r, 5, 40000);
    expect_matches_reference(p, vs, r, 3, 12345);
    expect_matches_reference(p, vs, r, 5, 1000000);
  }
  at::set_num_threads(previous);
}

TEST_F(VoxelizeTest, RunsOfPointsInOneCellMatchTheReference) {
  // The assignment takes runs of consecutive points in one cell together: runs longer and shorter
  // than max_points, cells that come back after other cells, out-of-range points inside a run,
  // and runs across the 8192-point chunks of the parallel passes; per-voxel caps from 1 to 12
  // cover the masked copy of up to 8 members and the loop beyond it.
  const std::vector<double> vs{0.1, 0.1, 0.1}, r{0, 0, 0, 6.4, 6.4, 1.6};  // 64 x 64 x 16 cells
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> cell_of(0, 2999), run_length(1, 12), axis(0, 63), level(0, 15);
  std::uniform_real_distribution<float> inside(0.01f, 0.09f), unit(0.0f, 1.0f);
  std::vector<std::array<float, 3>> cells(3000);
  for (auto& c : cells) c = {0.1f * axis(rng), 0.1f * axis(rng), 0.1f * level(rng)};
  std::vector<float> flat;
  while (flat.size() < 4 * 24000) {
    const auto& c = cells[cell_of(rng)];
    for (int k = run_length(rng); k > 0; --k) {
      const float x = unit(rng) < 0.05f ? -1.0f : c[0] + inside(rng);  // 1 in 20 out of range
      flat.insert(flat.end(), {x, c[1] + inside(rng), c[2] + inside(rng), unit(rng)});
    }
  }
  const at::Tensor p = at::tensor(flat).reshape({-1, 4});
  const int previous = at::get_num_threads();
  for (int threads : {1, 2, 4}) {
    at::set_num_threads(threads);
    for (int64_t cap : {1, 2, 5, 8, 9, 12}) expect_matches_reference(p, vs, r, cap, 1000000);
    expect_matches_reference(p, vs, r, 5, 1234);
  }
  at::set_num_threads(previous);
}

TEST_F(VoxelizeTest, GridsOf2To31CellsOrMoreUseWideKeys) {
  // Keys are 64 bits wide (with their own hash constants) from 2^31 cells on: a 3.3e9-cell grid,
  // just past that bound, and an 8e11-cell one. The points sit in a block of cells small enough
  // that voxels get several points, away from the origin so that the keys are large.
  for (const double v : {0.0125, 0.002}) {
    const std::vector<double> vs{v, v, v}, r{0, 0, 0, 40, 40, 4};
    const std::array<int64_t, 3> grid = ops::voxel_grid_size(vs, r);
    ASSERT_GE(grid[0] * grid[1] * grid[2], int64_t(1) << 31);
    const int64_t n = 20000;
    const at::Tensor cell = at::randint(0, 40, {n, 3}).to(at::kDouble) + at::tensor({500.0, 700.0, 100.0}, at::kDouble);
    const at::Tensor xyz = ((cell + at::rand({n, 3}, at::kDouble) * 0.8 + 0.1) * v).to(at::kFloat);
    const at::Tensor p = at::cat({xyz, at::rand({n, 1})}, 1).contiguous();
    expect_matches_reference(p, vs, r, 3, 1000000);
    expect_matches_reference(p, vs, r, 5, 4321);
  }
}

TEST_F(VoxelizeTest, Float64AndExtraFeatureColumns) {
  const at::Tensor p = at::rand({500, 6}, at::kDouble) * 2.2 - 0.1;
  auto [voxels, coords, num] = voxelize(p, {0.5, 0.5, 0.5}, {0, 0, 0, 2, 2, 2}, 100, 1000);
  EXPECT_EQ(voxels.scalar_type(), at::kDouble);
  ASSERT_EQ(voxels.size(2), 6);
  // No cap is hit, so every in-range point is in exactly one voxel, the one of its cell.
  const at::Tensor xyz = p.narrow(1, 0, 3);
  const int64_t in_range = ((xyz >= 0) & (xyz < 2)).all(1).sum().item<int64_t>();
  EXPECT_EQ(num.sum().item<int64_t>(), in_range);
  for (int64_t v = 0; v < voxels.size(0); ++v) {
    for (int64_t k = 0; k < num[v].item<int>(); ++k) {
      const at::Tensor cell = at::floor(voxels[v][k].narrow(0, 0, 3) / 0.5).to(at::kInt).flip(0);
      ASSERT_TRUE(at::equal(cell, coords[v])) << "voxel " << v;
    }
  }
}

TEST_F(VoxelizeTest, EmptyInput) {
  auto [voxels, coords, num] = voxelize(at::zeros({0, 4}), kUnitVoxel, kSmallRange, 5, 10);
  EXPECT_EQ(voxels.sizes(), (at::IntArrayRef{0, 5, 4}));
  EXPECT_EQ(coords.sizes(), (at::IntArrayRef{0, 3}));
  EXPECT_EQ(num.sizes(), (at::IntArrayRef{0}));
  // All points outside the range.
  auto [v2, c2, n2] = voxelize(pts({{-5, -5, -5, 0}}), kUnitVoxel, kSmallRange, 5, 10);
  EXPECT_EQ(v2.size(0), 0);
}

TEST_F(VoxelizeTest, MeanVfeAveragesFilledSlots) {
  const at::Tensor p = pts({{0.1f, 0.2f, 0.3f, 1}, {0.3f, 0.4f, 0.5f, 3}, {2.5f, 2.5f, 1.5f, 7}});
  auto [voxels, coords, num] = voxelize(p, kUnitVoxel, kSmallRange, 5, 10);
  const at::Tensor f = mean_vfe(voxels, num);
  ASSERT_EQ(f.sizes(), (at::IntArrayRef{2, 4}));
  EXPECT_TRUE(at::allclose(f[0], at::tensor({0.2f, 0.3f, 0.4f, 2.0f})));
  EXPECT_TRUE(at::allclose(f[1], at::tensor({2.5f, 2.5f, 1.5f, 7.0f})));
  // A voxel with count 0 divides by 1, not 0.
  const at::Tensor z = mean_vfe(at::zeros({1, 5, 3}), at::zeros({1}, at::kInt));
  EXPECT_TRUE(at::equal(z, at::zeros({1, 3})));
  STAL3D_EXPECT_THROWS_WITH(mean_vfe(voxels, num.narrow(0, 0, 1)), "num_points has 1 entries");
}

TEST_F(VoxelizeTest, BadInputGivesClearErrors) {
  STAL3D_EXPECT_THROWS_WITH(voxelize(at::zeros({4}), kUnitVoxel, kSmallRange, 5, 10),
                            "points must be a 2-D tensor");
  STAL3D_EXPECT_THROWS_WITH(voxelize(at::zeros({4, 2}), kUnitVoxel, kSmallRange, 5, 10),
                            "at least 3 columns");
  STAL3D_EXPECT_THROWS_WITH(voxelize(pts({{0, NAN, 0, 0}}), kUnitVoxel, kSmallRange, 5, 10),
                            "NaN or Inf in row 0");
  STAL3D_EXPECT_THROWS_WITH(voxelize(pts({{1, 1, 1, 0}, {0, 0, INFINITY, 0}}), kUnitVoxel, kSmallRange, 5, 10),
                            "NaN or Inf in row 1");
  STAL3D_EXPECT_THROWS_WITH(voxelize(at::zeros({4, 4}), {1, 0, 1}, kSmallRange, 5, 10),
                            "voxel_size[1] must be a positive number");
  STAL3D_EXPECT_THROWS_WITH(voxelize(at::zeros({4, 4}), {1, 1}, kSmallRange, 5, 10),
                            "voxel_size must have 3 values");
  STAL3D_EXPECT_THROWS_WITH(voxelize(at::zeros({4, 4}), kUnitVoxel, {0, 0, 0, 4, -1, 2}, 5, 10),
                            "max > min on axis 1");
  STAL3D_EXPECT_THROWS_WITH(voxelize(at::zeros({4, 4}), kUnitVoxel, kSmallRange, 0, 10),
                            "max_points_per_voxel must be positive");
  STAL3D_EXPECT_THROWS_WITH(voxelize(at::zeros({4, 4}, at::kInt), kUnitVoxel, kSmallRange, 5, 10),
                            "float32 or float64");
}

}  // namespace
}  // namespace stal3d::test
