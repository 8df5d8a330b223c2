#pragma once
#include <ATen/core/Tensor.h>

namespace stal3d::ops {

// Gradient reversal layer (Ganin & Lempitsky, ICML 2015): the identity in the forward pass (a copy
// of `x`), the incoming gradient times -lambda in the backward pass. `lambda` must be finite and
// >= 0; `x` floating point. Differentiable through the dispatcher's Autograd kernel.
//   at::Tensor reversed = stal3d::ops::grad_reverse(features, 0.5);
at::Tensor grad_reverse(const at::Tensor& x, double lambda);

}  // namespace stal3d::ops
