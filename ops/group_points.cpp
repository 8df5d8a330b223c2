#include "stal3d/ops/group_points.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace stal3d::ops {

at::Tensor group_points(const at::Tensor& features, const at::Tensor& idx) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::group_points", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&)>();
  return op.call(features, idx);
}

at::Tensor group_points_backward(const at::Tensor& grad_out, const at::Tensor& idx, int64_t num_points) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::group_points_backward", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&, int64_t)>();
  return op.call(grad_out, idx, num_points);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) {
  m.def("group_points(Tensor features, Tensor idx) -> Tensor");
  m.def("group_points_backward(Tensor grad_out, Tensor idx, int num_points) -> Tensor");
}

}  // namespace stal3d::ops
