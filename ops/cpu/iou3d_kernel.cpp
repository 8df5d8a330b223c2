// CPU kernels of the pairwise box IoU ops. Per-box geometry (corners frame, circumscribed radius,
// area) is computed once, then rows of the N x M matrix run in parallel; the circle reject makes
// far-apart pairs cost a few ns.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <vector>

#include "ops/check.h"
#include "ops/geometry/rotated_box.h"
#include "stal3d/ops/iou3d.h"

namespace stal3d::ops {
namespace {

using geometry::AlignedRect;
using geometry::BevBox;
using geometry::ZSpan;

void check_pair(const at::Tensor& a, const at::Tensor& b, const char* op) {
  detail::check_boxes(a, op, "boxes_a");
  detail::check_boxes(b, op, "boxes_b");
  detail::check_same_dtype(a, "boxes_a", b, "boxes_b", op);
}

template <typename T, typename Prep, typename Pair>
at::Tensor pairwise(const at::Tensor& a_in, const at::Tensor& b_in, Prep prep, Pair pair) {
  const at::Tensor a = a_in.contiguous(), b = b_in.contiguous();
  const int64_t n = a.size(0), m = b.size(0);
  at::Tensor out = at::zeros({n, m}, a.options());
  if (n == 0 || m == 0) return out;
  using Item = decltype(prep(static_cast<const T*>(nullptr)));
  std::vector<Item> pa(n), pb(m);
  const T* da = a.data_ptr<T>();
  const T* db = b.data_ptr<T>();
  for (int64_t i = 0; i < n; ++i) pa[i] = prep(da + 7 * i);
  for (int64_t j = 0; j < m; ++j) pb[j] = prep(db + 7 * j);
  T* o = out.data_ptr<T>();
  const int64_t grain = std::max<int64_t>(1, 16384 / m);
  at::parallel_for(0, n, grain, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      T* row = o + i * m;
      for (int64_t j = 0; j < m; ++j) row[j] = static_cast<T>(pair(pa[i], pb[j]));
    }
  });
  return out;
}

struct BevBox3d {
  BevBox bev;
  ZSpan z;
};

at::Tensor boxes_iou_bev_cpu(const at::Tensor& a, const at::Tensor& b) {
  check_pair(a, b, "boxes_iou_bev");
  at::Tensor out;
  AT_DISPATCH_FLOATING_TYPES(a.scalar_type(), "boxes_iou_bev", [&] {
    out = pairwise<scalar_t>(
        a, b, [](const scalar_t* p) { return geometry::make_bev_box(p); },
        [](const BevBox& x, const BevBox& y) { return geometry::rotated_iou_bev(x, y); });
  });
  return out;
}

at::Tensor boxes_iou_3d_cpu(const at::Tensor& a, const at::Tensor& b) {
  check_pair(a, b, "boxes_iou_3d");
  at::Tensor out;
  AT_DISPATCH_FLOATING_TYPES(a.scalar_type(), "boxes_iou_3d", [&] {
    out = pairwise<scalar_t>(
        a, b,
        [](const scalar_t* p) { return BevBox3d{geometry::make_bev_box(p), geometry::make_z_span(p)}; },
        [](const BevBox3d& x, const BevBox3d& y) {
          return geometry::rotated_iou_3d(x.bev, x.z, y.bev, y.z);
        });
  });
  return out;
}

at::Tensor boxes_iou_bev_nearest_cpu(const at::Tensor& a, const at::Tensor& b) {
  check_pair(a, b, "boxes_iou_bev_nearest");
  at::Tensor out;
  AT_DISPATCH_FLOATING_TYPES(a.scalar_type(), "boxes_iou_bev_nearest", [&] {
    out = pairwise<scalar_t>(
        a, b, [](const scalar_t* p) { return geometry::make_nearest_rect(p); },
        [](const AlignedRect& x, const AlignedRect& y) { return geometry::aligned_iou(x, y); });
  });
  return out;
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) {
  m.impl("boxes_iou_bev", &boxes_iou_bev_cpu);
  m.impl("boxes_iou_3d", &boxes_iou_3d_cpu);
  m.impl("boxes_iou_bev_nearest", &boxes_iou_bev_nearest_cpu);
}

}  // namespace stal3d::ops
