// CPU kernel of stal3d::grad_reverse: the forward pass is the identity. It returns a copy, not
// `x` itself, because the schema declares no aliasing (an alias would let in-place edits of the
// output reach the input behind autograd's back).

#include <ATen/ATen.h>
#include <torch/library.h>

#include <cmath>

#include "stal3d/ops/grad_reverse.h"

namespace stal3d::ops {
namespace {

at::Tensor grad_reverse_cpu(const at::Tensor& x, double lambda) {
  TORCH_CHECK(x.defined(), "stal3d::grad_reverse: x is an undefined tensor");
  TORCH_CHECK(at::isFloatingType(x.scalar_type()), "stal3d::grad_reverse: x must be floating point, got ",
              x.scalar_type());
  TORCH_CHECK(std::isfinite(lambda) && lambda >= 0, "stal3d::grad_reverse: lambda must be finite and >= 0, got ",
              lambda);
  return x.clone();
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) { m.impl("grad_reverse", &grad_reverse_cpu); }

}  // namespace stal3d::ops
