// Autograd kernel of stal3d::batch_norm_relu: saves the input, the output and the batch
// statistics, re-enters the op below autograd for the forward and calls
// stal3d::batch_norm_relu_backward for the gradients. The statistics are outputs without gradient.
// Double backward is not supported.

#include <torch/csrc/autograd/custom_function.h>
#include <torch/library.h>

#include "stal3d/ops/batch_norm_relu.h"

namespace stal3d::ops {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::Variable;
using torch::autograd::variable_list;

class BatchNormReluFunction : public torch::autograd::Function<BatchNormReluFunction> {
 public:
  static variable_list forward(AutogradContext* ctx, const Variable& features, const Variable& weight,
                               const Variable& bias, double eps, bool relu) {
    at::AutoDispatchBelowADInplaceOrView guard;
    auto [output, mean, var] = batch_norm_relu(features, weight, bias, eps, relu);
    ctx->save_for_backward({features, output, weight, mean, var});
    ctx->saved_data["eps"] = eps;
    ctx->saved_data["relu"] = relu;
    ctx->mark_non_differentiable({mean, var});
    return {output, mean, var};
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    const auto saved = ctx->get_saved_variables();
    const std::array<bool, 3> mask{ctx->needs_input_grad(0), ctx->needs_input_grad(1), ctx->needs_input_grad(2)};
    auto [grad_features, grad_weight, grad_bias] =
        batch_norm_relu_backward(grad_outputs[0], saved[0], saved[1], saved[2], saved[3], saved[4],
                                 ctx->saved_data["eps"].toDouble(), ctx->saved_data["relu"].toBool(), mask);
    return {grad_features, grad_weight, grad_bias, Variable(), Variable()};
  }
};

std::tuple<at::Tensor, at::Tensor, at::Tensor> batch_norm_relu_autograd(const at::Tensor& features,
                                                                        const at::Tensor& weight,
                                                                        const at::Tensor& bias, double eps,
                                                                        bool relu) {
  const variable_list out = BatchNormReluFunction::apply(features, weight, bias, eps, relu);
  return {out[0], out[1], out[2]};
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, Autograd, m) { m.impl("batch_norm_relu", &batch_norm_relu_autograd); }

}  // namespace stal3d::ops
