// CPU kernels of the points-in-boxes ops. Each box is tested only against the points inside its
// axis-aligned bounding square (centre +- circumscribed radius), a cheap reject for a LiDAR frame of
// 100k points and tens of boxes.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <vector>

#include "ops/check.h"
#include "ops/geometry/rotated_box.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::ops {
namespace {

void check_inputs(const at::Tensor& points, const at::Tensor& boxes, const char* op) {
  detail::check_shape(points, op, "points", 2, -1, 3, "[N, 3+] = (x, y, z, ...)");
  detail::check_floating(points, op, "points");
  detail::check_boxes(boxes, op, "boxes");
  detail::check_same_dtype(points, "points", boxes, "boxes", op);
}

template <typename T>
std::vector<geometry::BoxFrame> frames_of(const at::Tensor& boxes) {
  std::vector<geometry::BoxFrame> frames(boxes.size(0));
  const T* b = boxes.data_ptr<T>();
  for (size_t m = 0; m < frames.size(); ++m) frames[m] = geometry::make_box_frame(b + 7 * m);
  return frames;
}

template <typename T>
inline bool inside(const geometry::BoxFrame& f, const T* p) {
  const double x = p[0], y = p[1];
  if (x <= f.cx - f.radius || x >= f.cx + f.radius || y <= f.cy - f.radius || y >= f.cy + f.radius)
    return false;
  return geometry::point_in_box(f, x, y, p[2]);
}

at::Tensor points_in_boxes_mask_cpu(const at::Tensor& points_in, const at::Tensor& boxes_in) {
  check_inputs(points_in, boxes_in, "points_in_boxes_mask");
  const at::Tensor points = points_in.contiguous(), boxes = boxes_in.contiguous();
  const int64_t n = points.size(0), m = boxes.size(0), c = points.size(1);
  at::Tensor mask = at::zeros({m, n}, points.options().dtype(at::kBool));
  if (n == 0 || m == 0) return mask;
  AT_DISPATCH_FLOATING_TYPES(points.scalar_type(), "points_in_boxes_mask", [&] {
    const auto frames = frames_of<scalar_t>(boxes);
    const scalar_t* p = points.data_ptr<scalar_t>();
    bool* out = mask.data_ptr<bool>();
    at::parallel_for(0, n, 4096, [&](int64_t begin, int64_t end) {
      for (int64_t b = 0; b < m; ++b) {
        bool* row = out + b * n;
        for (int64_t i = begin; i < end; ++i) row[i] = inside(frames[b], p + i * c);
      }
    });
  });
  return mask;
}

at::Tensor points_in_boxes_index_cpu(const at::Tensor& points_in, const at::Tensor& boxes_in) {
  check_inputs(points_in, boxes_in, "points_in_boxes_index");
  const at::Tensor points = points_in.contiguous(), boxes = boxes_in.contiguous();
  const int64_t n = points.size(0), m = boxes.size(0), c = points.size(1);
  at::Tensor index = at::full({n}, -1, points.options().dtype(at::kLong));
  if (n == 0 || m == 0) return index;
  AT_DISPATCH_FLOATING_TYPES(points.scalar_type(), "points_in_boxes_index", [&] {
    const auto frames = frames_of<scalar_t>(boxes);
    const scalar_t* p = points.data_ptr<scalar_t>();
    int64_t* out = index.data_ptr<int64_t>();
    at::parallel_for(0, n, 4096, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        for (int64_t b = 0; b < m; ++b) {
          if (inside(frames[b], p + i * c)) {
            out[i] = b;
            break;
          }
        }
      }
    });
  });
  return index;
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) {
  m.impl("points_in_boxes_mask", &points_in_boxes_mask_cpu);
  m.impl("points_in_boxes_index", &points_in_boxes_index_cpu);
}

}  // namespace stal3d::ops
