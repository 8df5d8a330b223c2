// Autograd kernel of stal3d::grad_reverse: re-enters the op below autograd for the forward copy
// and returns -lambda * grad in the backward. The backward is plain ATen arithmetic, so double
// backward works too.

#include <torch/csrc/autograd/custom_function.h>
#include <torch/library.h>

#include "stal3d/ops/grad_reverse.h"

namespace stal3d::ops {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::Variable;
using torch::autograd::variable_list;

class GradReverseFunction : public torch::autograd::Function<GradReverseFunction> {
 public:
  static Variable forward(AutogradContext* ctx, const Variable& x, double lambda) {
    at::AutoDispatchBelowADInplaceOrView guard;
    ctx->saved_data["lambda"] = lambda;
    return grad_reverse(x, lambda);
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    const double lambda = ctx->saved_data["lambda"].toDouble();
    return {grad_outputs[0].mul(-lambda), Variable()};
  }
};

at::Tensor grad_reverse_autograd(const at::Tensor& x, double lambda) { return GradReverseFunction::apply(x, lambda); }

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, Autograd, m) { m.impl("grad_reverse", &grad_reverse_autograd); }

}  // namespace stal3d::ops
