// CPU kernel of stal3d::ball_query. The neighbours and their order are those of the reference
// CUDA kernel: the first nsample points of the query's frame, in point order, inside the radius.
// A small frame is scanned in point order (blocks of 64 points tested at a time, stopping at
// nsample); a large one is first binned into a grid of cells at least one radius wide, so a query
// tests only the 27 cells around its own and keeps the nsample lowest point indices among its hits.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "ops/check.h"
#include "stal3d/ops/ball_query.h"

namespace stal3d::ops {
namespace {

// Per-frame counts as int64, checked against the rows they split.
std::vector<int64_t> frame_counts(const at::Tensor& cnt, int64_t rows, const char* name, const char* rows_name) {
  const char* op = "ball_query";
  detail::check_shape(cnt, op, name, 1, -1, -1, "[B] points per frame");
  TORCH_CHECK(cnt.scalar_type() == at::kInt || cnt.scalar_type() == at::kLong, "stal3d::", op, ": ", name,
              " must be int32 or int64, got ", cnt.scalar_type());
  const at::Tensor c = cnt.to(at::kLong).contiguous();
  std::vector<int64_t> out(c.data_ptr<int64_t>(), c.data_ptr<int64_t>() + c.numel());
  int64_t total = 0;
  for (size_t f = 0; f < out.size(); ++f) {
    TORCH_CHECK(out[f] >= 0, "stal3d::", op, ": ", name, " must be >= 0, got ", out[f], " for frame ", f);
    total += out[f];
  }
  TORCH_CHECK(total == rows, "stal3d::", op, ": ", name, " sums to ", total, " but ", rows_name, " has ", rows,
              " rows");
  return out;
}

// The scan for queries [begin, end): px, py, pz are the points' coordinates apart (x, y, z arrays),
// so that a block of points is tested in vector registers.
template <typename T>
void query_range(const T* px, const T* py, const T* pz, const T* q, T r2, int64_t nsample,
                 const std::vector<int64_t>& point_begin, const std::vector<int64_t>& point_end, int64_t begin,
                 int64_t end, int64_t* out) {
  constexpr int64_t kBlock = 64;
  unsigned char hit[kBlock];
  for (int64_t j = begin; j < end; ++j) {
    int64_t* slots = out + j * nsample;
    const T qx = q[3 * j], qy = q[3 * j + 1], qz = q[3 * j + 2];
    int64_t found = 0;
    for (int64_t b = point_begin[j]; b < point_end[j] && found < nsample; b += kBlock) {
      const int64_t len = std::min(kBlock, point_end[j] - b);
#pragma omp simd
      for (int64_t t = 0; t < len; ++t) {
        const T dx = px[b + t] - qx, dy = py[b + t] - qy, dz = pz[b + t] - qz;
        hit[t] = dx * dx + dy * dy + dz * dz < r2;
      }
      for (int64_t t = 0; t < len && found < nsample; ++t) {
        if (!hit[t]) continue;
        if (found == 0) std::fill(slots, slots + nsample, b + t);
        slots[found++] = b + t;
      }
    }
    if (found == 0) std::fill(slots, slots + nsample, int64_t{-1});
  }
}

// Frames with at least this many points are binned into a grid (below it the scan is as fast).
constexpr int64_t kGridMinPoints = 256;

// One frame's points binned into cells of `cell` metres (>= the radius): the points of cell c are
// order[start[c] .. start[c + 1]), in point order.
template <typename T>
struct FrameGrid {
  T origin[3] = {0, 0, 0};
  T cell = 0;
  int64_t dims[3] = {0, 0, 0};
  std::vector<int64_t> start, order;

  // The cell coordinate of v, clamped to [-2, dims + 1] before the cast (a far query stays far and
  // cannot overflow the integer).
  int64_t cell_of(T v, int axis) const {
    const double c = std::floor((static_cast<double>(v) - origin[axis]) / cell);
    return static_cast<int64_t>(std::min(std::max(c, -2.0), static_cast<double>(dims[axis] + 1)));
  }
};

template <typename T>
FrameGrid<T> build_grid(const T* px, const T* py, const T* pz, int64_t begin, int64_t end, T radius) {
  FrameGrid<T> g;
  const T* axes[3] = {px, py, pz};
  T hi[3];
  for (int a = 0; a < 3; ++a) {
    g.origin[a] = *std::min_element(axes[a] + begin, axes[a] + end);
    hi[a] = *std::max_element(axes[a] + begin, axes[a] + end);
  }
  // Coarser cells (still >= the radius, so the 27 neighbours cover the ball) keep the cell count
  // near the point count when the frame is wide.
  const int64_t n = end - begin, cap = 4 * n + 1024;
  g.cell = radius;
  for (;;) {
    int64_t total = 1;
    for (int a = 0; a < 3; ++a) {
      const double cells = std::floor((static_cast<double>(hi[a]) - g.origin[a]) / g.cell) + 1;
      g.dims[a] = static_cast<int64_t>(std::min(cells, static_cast<double>(cap + 1)));
      total = g.dims[a] > cap ? cap + 1 : std::min<int64_t>(total * g.dims[a], cap + 1);
    }
    if (total <= cap) break;
    g.cell *= 2;
  }
  std::vector<int64_t> cell_index(n);
  g.start.assign(g.dims[0] * g.dims[1] * g.dims[2] + 1, 0);
  for (int64_t i = 0; i < n; ++i) {
    const int64_t p = begin + i;
    const int64_t cx = std::min(g.cell_of(px[p], 0), g.dims[0] - 1), cy = std::min(g.cell_of(py[p], 1), g.dims[1] - 1),
                  cz = std::min(g.cell_of(pz[p], 2), g.dims[2] - 1);
    cell_index[i] = (cz * g.dims[1] + cy) * g.dims[0] + cx;
    ++g.start[cell_index[i] + 1];
  }
  for (size_t c = 1; c < g.start.size(); ++c) g.start[c] += g.start[c - 1];
  g.order.resize(n);
  std::vector<int64_t> fill(g.start.begin(), g.start.end() - 1);
  for (int64_t i = 0; i < n; ++i) g.order[fill[cell_index[i]]++] = begin + i;  // stable: point order per cell
  return g;
}

// The grid search for query j: every hit of the 27 cells, then the nsample lowest indices in order.
template <typename T>
void query_grid(const FrameGrid<T>& g, const T* px, const T* py, const T* pz, const T* q, T r2, int64_t nsample,
                int64_t j, std::vector<int64_t>& hits, int64_t* slots) {
  const T qx = q[3 * j], qy = q[3 * j + 1], qz = q[3 * j + 2];
  const int64_t c[3] = {g.cell_of(qx, 0), g.cell_of(qy, 1), g.cell_of(qz, 2)};
  int64_t lo[3], up[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max<int64_t>(c[a] - 1, 0);
    up[a] = std::min<int64_t>(c[a] + 1, g.dims[a] - 1);
  }
  hits.clear();
  for (int64_t z = lo[2]; z <= up[2]; ++z) {
    for (int64_t y = lo[1]; y <= up[1]; ++y) {
      for (int64_t x = lo[0]; x <= up[0]; ++x) {
        const int64_t cell = (z * g.dims[1] + y) * g.dims[0] + x;
        for (int64_t k = g.start[cell]; k < g.start[cell + 1]; ++k) {
          const int64_t p = g.order[k];
          const T dx = px[p] - qx, dy = py[p] - qy, dz = pz[p] - qz;
          if (dx * dx + dy * dy + dz * dz < r2) hits.push_back(p);
        }
      }
    }
  }
  if (hits.empty()) {
    std::fill(slots, slots + nsample, int64_t{-1});
    return;
  }
  const int64_t found = std::min<int64_t>(nsample, static_cast<int64_t>(hits.size()));
  std::partial_sort(hits.begin(), hits.begin() + found, hits.end());
  std::copy(hits.begin(), hits.begin() + found, slots);
  std::fill(slots + found, slots + nsample, hits[0]);
}

at::Tensor ball_query_cpu(const at::Tensor& xyz_in, const at::Tensor& xyz_batch_cnt, const at::Tensor& new_xyz_in,
                          const at::Tensor& new_xyz_batch_cnt, double radius, int64_t nsample) {
  const char* op = "ball_query";
  detail::check_shape(xyz_in, op, "xyz", 2, 3, -1, "[N, 3]");
  detail::check_shape(new_xyz_in, op, "new_xyz", 2, 3, -1, "[M, 3]");
  detail::check_floating(xyz_in, op, "xyz");
  detail::check_same_dtype(xyz_in, "xyz", new_xyz_in, "new_xyz", op);
  detail::check_finite(xyz_in, op, "xyz");
  detail::check_finite(new_xyz_in, op, "new_xyz");
  TORCH_CHECK(std::isfinite(radius) && radius > 0, "stal3d::", op, ": radius must be finite and > 0, got ", radius);
  TORCH_CHECK(nsample > 0, "stal3d::", op, ": nsample must be > 0, got ", nsample);
  const std::vector<int64_t> n_cnt = frame_counts(xyz_batch_cnt, xyz_in.size(0), "xyz_batch_cnt", "xyz");
  const std::vector<int64_t> m_cnt = frame_counts(new_xyz_batch_cnt, new_xyz_in.size(0), "new_xyz_batch_cnt", "new_xyz");
  TORCH_CHECK(n_cnt.size() == m_cnt.size(), "stal3d::", op, ": xyz_batch_cnt has ", n_cnt.size(),
              " frames but new_xyz_batch_cnt has ", m_cnt.size());
  const int64_t m = new_xyz_in.size(0);
  // Frame of each query and the first point row of its frame.
  std::vector<int64_t> point_begin(m), point_end(m);
  for (size_t f = 0, q = 0, p = 0; f < n_cnt.size(); p += n_cnt[f], ++f) {
    for (int64_t k = 0; k < m_cnt[f]; ++k, ++q) {
      point_begin[q] = static_cast<int64_t>(p);
      point_end[q] = static_cast<int64_t>(p) + n_cnt[f];
    }
  }
  const at::Tensor xyz = xyz_in.contiguous(), new_xyz = new_xyz_in.contiguous();
  at::Tensor index = at::empty({m, nsample}, xyz.options().dtype(at::kLong));
  AT_DISPATCH_FLOATING_TYPES(xyz.scalar_type(), "ball_query", [&] {
    const int64_t n = xyz.size(0);
    std::vector<scalar_t> soa(3 * n);
    const scalar_t* p = xyz.data_ptr<scalar_t>();
    for (int64_t i = 0; i < n; ++i) {
      soa[i] = p[3 * i];
      soa[n + i] = p[3 * i + 1];
      soa[2 * n + i] = p[3 * i + 2];
    }
    const scalar_t* q = new_xyz.data_ptr<scalar_t>();
    const scalar_t r2 = static_cast<scalar_t>(radius * radius);
    int64_t* out = index.data_ptr<int64_t>();
    const scalar_t* px = soa.data();
    const scalar_t* py = px + n;
    const scalar_t* pz = py + n;
    // The grid of each large frame (frames with few points or no queries keep an empty one: scanned).
    std::vector<FrameGrid<scalar_t>> grids(n_cnt.size());
    std::vector<int64_t> frame_of_query(m);
    for (size_t f = 0, p0 = 0, q0 = 0; f < n_cnt.size(); p0 += n_cnt[f], q0 += m_cnt[f], ++f) {
      for (int64_t k = 0; k < m_cnt[f]; ++k) frame_of_query[q0 + k] = static_cast<int64_t>(f);
      if (n_cnt[f] >= kGridMinPoints && m_cnt[f] > 0) {
        grids[f] = build_grid(px, py, pz, static_cast<int64_t>(p0), static_cast<int64_t>(p0) + n_cnt[f],
                              static_cast<scalar_t>(radius));
      }
    }
    at::parallel_for(0, m, 64, [&](int64_t begin, int64_t end) {
      std::vector<int64_t> hits;
      for (int64_t j = begin; j < end; ++j) {
        const FrameGrid<scalar_t>& g = grids[frame_of_query[j]];
        if (g.order.empty()) {
          query_range(px, py, pz, q, r2, nsample, point_begin, point_end, j, j + 1, out);
        } else {
          query_grid(g, px, py, pz, q, r2, nsample, j, hits, out + j * nsample);
        }
      }
    });
  });
  return index;
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) { m.impl("ball_query", &ball_query_cpu); }

}  // namespace stal3d::ops
