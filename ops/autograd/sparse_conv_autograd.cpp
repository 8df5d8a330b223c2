// Autograd kernel of stal3d::sparse_conv: saves the inputs and the rulebook, re-enters the op below
// autograd for the forward, and calls stal3d::sparse_conv_backward for the gradients. Double
// backward is not supported (the backward op has no autograd kernel of its own).

#include <torch/csrc/autograd/custom_function.h>
#include <torch/library.h>

#include "stal3d/ops/sparse_conv.h"

namespace stal3d::ops {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::Variable;
using torch::autograd::variable_list;

class SparseConvFunction : public torch::autograd::Function<SparseConvFunction> {
 public:
  static Variable forward(AutogradContext* ctx, const Variable& features, const Variable& weight,
                          const at::Tensor& in_rows, const at::Tensor& out_rows, const at::Tensor& offset_splits,
                          int64_t num_out, bool subm, bool bf16) {
    at::AutoDispatchBelowADInplaceOrView guard;
    ctx->save_for_backward({features, weight, in_rows, out_rows, offset_splits});
    ctx->saved_data["subm"] = subm;
    ctx->saved_data["bf16"] = bf16;
    return sparse_conv(features, weight, in_rows, out_rows, offset_splits, num_out, subm, bf16);
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    const auto saved = ctx->get_saved_variables();
    const bool subm = ctx->saved_data["subm"].toBool();
    const bool bf16 = ctx->saved_data["bf16"].toBool();
    const std::array<bool, 2> mask{ctx->needs_input_grad(0), ctx->needs_input_grad(1)};
    auto [grad_features, grad_weight] = sparse_conv_backward(grad_outputs[0], saved[0], saved[1], saved[2],
                                                             saved[3], saved[4], subm, mask, bf16);
    return {grad_features, grad_weight, Variable(), Variable(), Variable(), Variable(), Variable(), Variable()};
  }
};

at::Tensor sparse_conv_autograd(const at::Tensor& features, const at::Tensor& weight, const at::Tensor& in_rows,
                                const at::Tensor& out_rows, const at::Tensor& offset_splits, int64_t num_out,
                                bool subm, bool bf16) {
  return SparseConvFunction::apply(features, weight, in_rows, out_rows, offset_splits, num_out, subm, bf16);
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, Autograd, m) { m.impl("sparse_conv", &sparse_conv_autograd); }

}  // namespace stal3d::ops
