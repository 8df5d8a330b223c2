#include "stal3d/ops/points_in_boxes.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace stal3d::ops {

at::Tensor points_in_boxes_mask(const at::Tensor& points, const at::Tensor& boxes) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::points_in_boxes_mask", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&)>();
  return op.call(points, boxes);
}

at::Tensor points_in_boxes_index(const at::Tensor& points, const at::Tensor& boxes) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::points_in_boxes_index", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&)>();
  return op.call(points, boxes);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) {
  m.def("points_in_boxes_mask(Tensor points, Tensor boxes) -> Tensor");
  m.def("points_in_boxes_index(Tensor points, Tensor boxes) -> Tensor");
}

}  // namespace stal3d::ops
