#include "stal3d/ops/iou3d.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace stal3d::ops {
at::Tensor boxes_iou_bev(const at::Tensor& boxes_a, const at::Tensor& boxes_b) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::boxes_iou_bev", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&)>();
  return op.call(boxes_a, boxes_b);
}

at::Tensor boxes_iou_3d(const at::Tensor& boxes_a, const at::Tensor& boxes_b) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::boxes_iou_3d", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&)>();
  return op.call(boxes_a, boxes_b);
}

at::Tensor boxes_iou_bev_nearest(const at::Tensor& boxes_a, const at::Tensor& boxes_b) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::boxes_iou_bev_nearest", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&)>();
  return op.call(boxes_a, boxes_b);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) {
  m.def("boxes_iou_bev(Tensor boxes_a, Tensor boxes_b) -> Tensor");
  m.def("boxes_iou_3d(Tensor boxes_a, Tensor boxes_b) -> Tensor");
  m.def("boxes_iou_bev_nearest(Tensor boxes_a, Tensor boxes_b) -> Tensor");
}

}  // namespace stal3d::ops
