#include "stal3d/data/augment/box_points.h"

#include <ATen/ATen.h>

#include <cmath>

#include "stal3d/ops/iou3d.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::data::augment {

Box7 box_row(const at::Tensor& boxes, int64_t i) {
  auto a = boxes.accessor<float, 2>();
  Box7 b;
  for (int k = 0; k < 7; ++k) b[k] = a[i][k];
  return b;
}

void set_box_row(at::Tensor& boxes, int64_t i, const Box7& b) {
  auto a = boxes.accessor<float, 2>();
  for (int k = 0; k < 7; ++k) a[i][k] = static_cast<float>(b[k]);
}

at::Tensor points_in_box(const at::Tensor& points, const Box7& box) {
  at::Tensor b = at::empty({1, 7}, at::kFloat);
  set_box_row(b, 0, box);
  return ops::points_in_boxes_mask(points.narrow(1, 0, 3).contiguous(), b)[0];
}

void transform_box_points(at::Tensor& points, const at::Tensor& idx, const Box7& box,
                          const std::array<double, 3>& scale, double extra_heading,
                          const std::array<double, 3>& new_centre) {
  const int64_t n = idx.size(0);
  if (n == 0) return;
  const int64_t stride = points.size(1);
  float* p = points.data_ptr<float>();
  const int64_t* id = idx.data_ptr<int64_t>();
  const double c0 = std::cos(-box[6]), s0 = std::sin(-box[6]);
  const double c1 = std::cos(box[6] + extra_heading), s1 = std::sin(box[6] + extra_heading);
  for (int64_t j = 0; j < n; ++j) {
    float* q = p + id[j] * stride;
    const double x = q[0] - box[0], y = q[1] - box[1], z = q[2] - box[2];
    const double lx = (x * c0 - y * s0) * scale[0], ly = (x * s0 + y * c0) * scale[1], lz = z * scale[2];
    q[0] = static_cast<float>(lx * c1 - ly * s1 + new_centre[0]);
    q[1] = static_cast<float>(lx * s1 + ly * c1 + new_centre[1]);
    q[2] = static_cast<float>(lz + new_centre[2]);
  }
}

int64_t first_free_candidate(const at::Tensor& candidates, const at::Tensor& boxes, int64_t self) {
  const int64_t m = boxes.size(0);
  if (m <= 1) return 0;
  at::Tensor others = at::cat({boxes.narrow(0, 0, self), boxes.narrow(0, self + 1, m - self - 1)}, 0);
  const at::Tensor free = std::get<0>(ops::boxes_iou_bev(candidates, others).max(1)).eq(0);
  const at::Tensor where = free.nonzero();
  return where.size(0) == 0 ? -1 : where[0][0].item<int64_t>();
}

void remove_xor_points(at::Tensor& points, const at::Tensor& before_mask, const Box7& box) {
  const at::Tensor keep = before_mask.logical_xor(points_in_box(points, box)).logical_not();
  if (!keep.all().item<bool>()) points = points.index_select(0, keep.nonzero().view({-1})).contiguous();
}

}  // namespace stal3d::data::augment
