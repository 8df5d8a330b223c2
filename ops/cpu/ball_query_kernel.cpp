// CPU kernel of stal3d::ball_query: a scan of the query's frame in point order, so that the
// neighbours and their order are those of the reference CUDA kernel, which also stops at nsample.
// The scan tests blocks of 64 points at a time, then walks the block's hits.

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
    at::parallel_for(0, m, 64, [&](int64_t begin, int64_t end) {
      query_range(soa.data(), soa.data() + n, soa.data() + 2 * n, q, r2, nsample, point_begin, point_end, begin, end,
                  out);
    });
  });
  return index;
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) { m.impl("ball_query", &ball_query_cpu); }

}  // namespace stal3d::ops
