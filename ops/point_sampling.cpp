#include "stal3d/ops/point_sampling.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace stal3d::ops {

at::Tensor furthest_point_sample(const at::Tensor& xyz, int64_t npoint) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::furthest_point_sample", "")
                             .typed<at::Tensor(const at::Tensor&, int64_t)>();
  return op.call(xyz, npoint);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) { m.def("furthest_point_sample(Tensor xyz, int npoint) -> Tensor"); }

}  // namespace stal3d::ops
