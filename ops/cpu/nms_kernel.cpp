// CPU kernel of stal3d::nms_rotated. Boxes are visited in score order and each candidate is
// compared with the boxes kept so far (equivalent to suppressing forward from each kept box, but it
// stops as soon as `post_max_size` boxes are kept and never touches boxes that cannot matter). The
// circumscribed-circle reject inside rotated_overlap makes most comparisons a few ns.

#include <ATen/ATen.h>
#include <torch/library.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "ops/check.h"
#include "ops/geometry/rotated_box.h"
#include "stal3d/ops/nms.h"

namespace stal3d::ops {
namespace {

template <typename T>
std::vector<int64_t> nms_impl(const at::Tensor& boxes, const at::Tensor& scores, double threshold,
                              int64_t pre_max_size, int64_t post_max_size) {
  const int64_t n = boxes.size(0);
  const T* b = boxes.data_ptr<T>();
  const T* s = scores.data_ptr<T>();
  std::vector<int64_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  const int64_t considered = pre_max_size > 0 ? std::min(pre_max_size, n) : n;
  auto by_score = [s](int64_t i, int64_t j) { return s[i] > s[j] || (s[i] == s[j] && i < j); };
  if (considered < n) {
    std::partial_sort(order.begin(), order.begin() + considered, order.end(), by_score);
    order.resize(considered);
  } else {
    std::sort(order.begin(), order.end(), by_score);
  }
  const int64_t limit = post_max_size > 0 ? post_max_size : considered;

  std::vector<geometry::BevBox> kept_boxes;
  std::vector<int64_t> keep;
  kept_boxes.reserve(std::min(limit, considered));
  keep.reserve(std::min(limit, considered));
  for (const int64_t idx : order) {
    if (static_cast<int64_t>(keep.size()) >= limit) break;
    const geometry::BevBox cand = geometry::make_bev_box(b + 7 * idx);
    bool suppressed = false;
    for (const geometry::BevBox& k : kept_boxes) {
      if (geometry::rotated_iou_bev(k, cand) > threshold) {
        suppressed = true;
        break;
      }
    }
    if (!suppressed) {
      kept_boxes.push_back(cand);
      keep.push_back(idx);
    }
  }
  return keep;
}

at::Tensor nms_rotated_cpu(const at::Tensor& boxes, const at::Tensor& scores, double iou_threshold,
                           int64_t pre_max_size, int64_t post_max_size) {
  detail::check_boxes(boxes, "nms_rotated", "boxes");
  detail::check_shape(scores, "nms_rotated", "scores", 1, -1, -1, "[N]");
  detail::check_same_dtype(boxes, "boxes", scores, "scores", "nms_rotated");
  TORCH_CHECK(scores.size(0) == boxes.size(0), "stal3d::nms_rotated: scores has ", scores.size(0),
              " entries but boxes has ", boxes.size(0), " rows");
  detail::check_finite(scores, "nms_rotated", "scores");
  TORCH_CHECK(std::isfinite(iou_threshold), "stal3d::nms_rotated: iou_threshold must be finite, got ",
              iou_threshold);
  const at::Tensor b = boxes.contiguous(), s = scores.contiguous();
  std::vector<int64_t> keep;
  AT_DISPATCH_FLOATING_TYPES(b.scalar_type(), "nms_rotated", [&] {
    keep = nms_impl<scalar_t>(b, s, iou_threshold, pre_max_size, post_max_size);
  });
  at::Tensor out = at::empty({static_cast<int64_t>(keep.size())}, b.options().dtype(at::kLong));
  std::copy(keep.begin(), keep.end(), out.data_ptr<int64_t>());
  return out;
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) { m.impl("nms_rotated", &nms_rotated_cpu); }

}  // namespace stal3d::ops
