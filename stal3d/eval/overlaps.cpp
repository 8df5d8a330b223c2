#include "stal3d/eval/overlaps.h"

#include <ATen/ATen.h>

#include <algorithm>

#include "stal3d/eval/difficulty.h"
#include "stal3d/ops/iou3d.h"

namespace stal3d::eval {

double image_box_overlap(const std::array<double, 4>& a, const std::array<double, 4>& b,
                         int criterion) {
  const double w = std::min(a[2], b[2]) - std::max(a[0], b[0]);
  const double h = std::min(a[3], b[3]) - std::max(a[1], b[1]);
  if (w <= 0 || h <= 0) return 0.0;
  const double inter = w * h;
  const double area_a = (a[2] - a[0]) * (a[3] - a[1]);
  if (criterion == 0) return inter / area_a;
  const double area_b = (b[2] - b[0]) * (b[3] - b[1]);
  return inter / (area_a + area_b - inter);
}

std::array<double, 7> camera_box_to_ground_frame(const data::KittiObject& o) {
  return {o.x, o.z, -o.y + 0.5 * o.h, o.l, o.w, o.h, -o.ry};
}

FrameOverlaps compute_frame_overlaps(const std::vector<data::KittiObject>& gt,
                                     const std::vector<data::KittiObject>& det) {
  FrameOverlaps f;
  f.num_det = static_cast<int>(det.size());
  f.num_gt = static_cast<int>(gt.size());
  const size_t n = static_cast<size_t>(f.num_det) * f.num_gt;
  f.bbox.assign(n, 0.0);
  f.bev.assign(n, 0.0);
  f.box3d.assign(n, 0.0);
  if (n == 0) return f;
  for (int i = 0; i < f.num_det; ++i)
    for (int j = 0; j < f.num_gt; ++j)
      f.bbox[static_cast<size_t>(i) * f.num_gt + j] = image_box_overlap(det[i].bbox, gt[j].bbox);

  // DontCare rows have negative sizes far away; leave them out of the op's input.
  std::vector<int> gt_cols;
  std::vector<double> gt_flat, det_flat;
  for (int j = 0; j < f.num_gt; ++j) {
    if (same_class(gt[j].type, "DontCare")) continue;
    gt_cols.push_back(j);
    const auto b = camera_box_to_ground_frame(gt[j]);
    gt_flat.insert(gt_flat.end(), b.begin(), b.end());
  }
  if (gt_cols.empty()) return f;
  for (const auto& d : det) {
    const auto b = camera_box_to_ground_frame(d);
    det_flat.insert(det_flat.end(), b.begin(), b.end());
  }
  const auto opts = at::TensorOptions(at::kDouble);
  const int64_t m = static_cast<int64_t>(gt_cols.size());
  const at::Tensor g = at::from_blob(gt_flat.data(), {m, 7}, opts);
  const at::Tensor d = at::from_blob(det_flat.data(), {f.num_det, 7}, opts);
  const at::Tensor bev = ops::boxes_iou_bev(d, g).contiguous();
  const at::Tensor b3 = ops::boxes_iou_3d(d, g).contiguous();
  const double* pb = bev.data_ptr<double>();
  const double* p3 = b3.data_ptr<double>();
  for (int i = 0; i < f.num_det; ++i) {
    for (int64_t k = 0; k < m; ++k) {
      const size_t dst = static_cast<size_t>(i) * f.num_gt + gt_cols[k];
      f.bev[dst] = pb[i * m + k];
      f.box3d[dst] = p3[i * m + k];
    }
  }
  return f;
}

}  // namespace stal3d::eval
