#include "stal3d/ops/nms.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace stal3d::ops {

at::Tensor nms_rotated(const at::Tensor& boxes, const at::Tensor& scores, double iou_threshold,
                       int64_t pre_max_size, int64_t post_max_size) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("stal3d::nms_rotated", "")
          .typed<at::Tensor(const at::Tensor&, const at::Tensor&, double, int64_t, int64_t)>();
  return op.call(boxes, scores, iou_threshold, pre_max_size, post_max_size);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) {
  m.def(
      "nms_rotated(Tensor boxes, Tensor scores, float iou_threshold, int pre_max_size=-1, "
      "int post_max_size=-1) -> Tensor");
}

}  // namespace stal3d::ops
