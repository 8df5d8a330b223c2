#include "stal3d/ops/ball_query.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace stal3d::ops {

at::Tensor ball_query(const at::Tensor& xyz, const at::Tensor& xyz_batch_cnt, const at::Tensor& new_xyz,
                      const at::Tensor& new_xyz_batch_cnt, double radius, int64_t nsample) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("stal3d::ball_query", "")
          .typed<at::Tensor(const at::Tensor&, const at::Tensor&, const at::Tensor&, const at::Tensor&, double,
                            int64_t)>();
  return op.call(xyz, xyz_batch_cnt, new_xyz, new_xyz_batch_cnt, radius, nsample);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) {
  m.def("ball_query(Tensor xyz, Tensor xyz_batch_cnt, Tensor new_xyz, Tensor new_xyz_batch_cnt, float radius, "
        "int nsample) -> Tensor");
}

}  // namespace stal3d::ops
