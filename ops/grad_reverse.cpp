#include "stal3d/ops/grad_reverse.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace stal3d::ops {

at::Tensor grad_reverse(const at::Tensor& x, double lambda) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::grad_reverse", "")
                             .typed<at::Tensor(const at::Tensor&, double)>();
  return op.call(x, lambda);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) { m.def("grad_reverse(Tensor x, float lambda) -> Tensor"); }

}  // namespace stal3d::ops
