// CPU kernels of stal3d::group_points and its backward. The backward splits the work by channel,
// not by group: every thread then owns whole columns of the gradient and the sums need no atomics,
// and each column's additions run in group order, so the result does not depend on the thread count.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include "ops/check.h"
#include "stal3d/ops/group_points.h"

namespace stal3d::ops {
namespace {

void check_index(const at::Tensor& idx, int64_t num_points, const char* op) {
  detail::check_shape(idx, op, "idx", 2, -1, -1, "[M, S]");
  TORCH_CHECK(idx.scalar_type() == at::kLong, "stal3d::", op, ": idx must be int64, got ", idx.scalar_type());
  if (idx.numel() == 0) return;
  const auto range = at::aminmax(idx);  // one pass over the indices
  const int64_t lo = std::get<0>(range).item<int64_t>(), hi = std::get<1>(range).item<int64_t>();
  TORCH_CHECK(lo >= -1 && hi < num_points, "stal3d::", op, ": idx must lie in [-1, ", num_points,
              ") (a row of features or -1 for an empty slot), got values in [", lo, ", ", hi, "]");
}

at::Tensor group_points_cpu(const at::Tensor& features_in, const at::Tensor& idx_in) {
  const char* op = "group_points";
  detail::check_shape(features_in, op, "features", 2, -1, -1, "[N, C]");
  detail::check_floating(features_in, op, "features");
  check_index(idx_in, features_in.size(0), op);
  const at::Tensor features = features_in.contiguous(), idx = idx_in.contiguous();
  const int64_t m = idx.size(0), s = idx.size(1), c = features.size(1);
  at::Tensor out = at::empty({m, c, s}, features.options());
  AT_DISPATCH_FLOATING_TYPES(features.scalar_type(), "group_points", [&] {
    const scalar_t* f = features.data_ptr<scalar_t>();
    const int64_t* ix = idx.data_ptr<int64_t>();
    scalar_t* o = out.data_ptr<scalar_t>();
    at::parallel_for(0, m, 16, [&](int64_t begin, int64_t end) {
      for (int64_t g = begin; g < end; ++g) {
        for (int64_t k = 0; k < s; ++k) {
          const int64_t row = ix[g * s + k];
          scalar_t* dst = o + g * c * s + k;
          if (row < 0) {
            for (int64_t ch = 0; ch < c; ++ch) dst[ch * s] = 0;
          } else {
            const scalar_t* src = f + row * c;
            for (int64_t ch = 0; ch < c; ++ch) dst[ch * s] = src[ch];
          }
        }
      }
    });
  });
  return out;
}

at::Tensor group_points_backward_cpu(const at::Tensor& grad_in, const at::Tensor& idx_in, int64_t num_points) {
  const char* op = "group_points_backward";
  detail::check_shape(grad_in, op, "grad_out", 3, -1, -1, "[M, C, S]");
  detail::check_floating(grad_in, op, "grad_out");
  TORCH_CHECK(num_points >= 0, "stal3d::", op, ": num_points must be >= 0, got ", num_points);
  check_index(idx_in, num_points, op);
  TORCH_CHECK(idx_in.size(0) == grad_in.size(0) && idx_in.size(1) == grad_in.size(2), "stal3d::", op,
              ": grad_out [M, C, S] must match idx [M, S], got ", grad_in.sizes(), " and ", idx_in.sizes());
  const at::Tensor grad = grad_in.contiguous(), idx = idx_in.contiguous();
  const int64_t m = idx.size(0), s = idx.size(1), c = grad.size(1);
  at::Tensor out = at::zeros({num_points, c}, grad.options());
  AT_DISPATCH_FLOATING_TYPES(grad.scalar_type(), "group_points_backward", [&] {
    const scalar_t* g = grad.data_ptr<scalar_t>();
    const int64_t* ix = idx.data_ptr<int64_t>();
    scalar_t* o = out.data_ptr<scalar_t>();
    at::parallel_for(0, c, 4, [&](int64_t begin, int64_t end) {
      for (int64_t grp = 0; grp < m; ++grp) {
        for (int64_t k = 0; k < s; ++k) {
          const int64_t row = ix[grp * s + k];
          if (row < 0) continue;
          const scalar_t* src = g + grp * c * s + k;
          scalar_t* dst = o + row * c;
          for (int64_t ch = begin; ch < end; ++ch) dst[ch] += src[ch * s];
        }
      }
    });
  });
  return out;
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) {
  m.impl("group_points", &group_points_cpu);
  m.impl("group_points_backward", &group_points_backward_cpu);
}

}  // namespace stal3d::ops
