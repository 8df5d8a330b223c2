// CPU kernel of stal3d::furthest_point_sample. One cloud per task: the sweeps of one pick take a
// few microseconds for 16k points, too short to split across threads at every one of thousands of
// picks.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <limits>
#include <vector>

#include "ops/check.h"
#include "stal3d/ops/point_sampling.h"

namespace stal3d::ops {
namespace {

// Each pick is two sweeps over the cloud, both vectorisable: the first lowers each point's
// distance to the picks so far and finds the largest, the second finds the first point holding it
// (the lowest index wins a tie, as in the CUDA reduction). Coordinates are copied apart (x, y, z
// arrays) so that the sweeps read contiguous memory.
template <typename T>
void sample_cloud(const T* xyz, int64_t n, int64_t npoint, int64_t* out, std::vector<T>& buffer) {
  if (npoint == 0) return;
  buffer.resize(4 * n);
  T* const x = buffer.data();
  T* const y = x + n;
  T* const z = y + n;
  T* const nearest = z + n;
  for (int64_t i = 0; i < n; ++i) {
    x[i] = xyz[3 * i];
    y[i] = xyz[3 * i + 1];
    z[i] = xyz[3 * i + 2];
    nearest[i] = std::numeric_limits<T>::infinity();
  }
  int64_t last = 0;
  out[0] = 0;
  for (int64_t k = 1; k < npoint; ++k) {
    const T lx = x[last], ly = y[last], lz = z[last];
    T best = -1;
#pragma omp simd reduction(max : best)
    for (int64_t i = 0; i < n; ++i) {
      const T dx = x[i] - lx, dy = y[i] - ly, dz = z[i] - lz;
      const T d = dx * dx + dy * dy + dz * dz;
      const T m = d < nearest[i] ? d : nearest[i];
      nearest[i] = m;
      best = m > best ? m : best;
    }
    int64_t i = 0;
    while (nearest[i] != best) ++i;
    out[k] = last = i;
  }
}

at::Tensor furthest_point_sample_cpu(const at::Tensor& xyz_in, int64_t npoint) {
  const char* op = "furthest_point_sample";
  detail::check_shape(xyz_in, op, "xyz", 3, 3, -1, "[B, N, 3]");
  detail::check_floating(xyz_in, op, "xyz");
  detail::check_finite(xyz_in, op, "xyz");
  const int64_t b = xyz_in.size(0), n = xyz_in.size(1);
  TORCH_CHECK(npoint >= 0 && npoint <= n, "stal3d::", op, ": npoint must be in [0, N = ", n,
              "] (repeat the picks for more samples than points), got ", npoint);
  const at::Tensor xyz = xyz_in.contiguous();
  at::Tensor index = at::empty({b, npoint}, xyz.options().dtype(at::kLong));
  AT_DISPATCH_FLOATING_TYPES(xyz.scalar_type(), "furthest_point_sample", [&] {
    const scalar_t* p = xyz.data_ptr<scalar_t>();
    int64_t* out = index.data_ptr<int64_t>();
    at::parallel_for(0, b, 1, [&](int64_t begin, int64_t end) {
      std::vector<scalar_t> buffer;
      for (int64_t c = begin; c < end; ++c) sample_cloud(p + c * n * 3, n, npoint, out + c * npoint, buffer);
    });
  });
  return index;
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) { m.impl("furthest_point_sample", &furthest_point_sample_cpu); }

}  // namespace stal3d::ops
