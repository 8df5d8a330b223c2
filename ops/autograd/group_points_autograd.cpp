// Autograd kernel of stal3d::group_points: the forward re-enters the op below autograd, the
// backward is stal3d::group_points_backward (not differentiable again: nothing downstream needs a
// second derivative of a gather).

#include <torch/csrc/autograd/custom_function.h>
#include <torch/library.h>

#include "stal3d/ops/group_points.h"

namespace stal3d::ops {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::Variable;
using torch::autograd::variable_list;

class GroupPointsFunction : public torch::autograd::Function<GroupPointsFunction> {
 public:
  static Variable forward(AutogradContext* ctx, const Variable& features, const Variable& idx) {
    at::AutoDispatchBelowADInplaceOrView guard;
    ctx->save_for_backward({idx});
    ctx->saved_data["num_points"] = features.size(0);
    return group_points(features, idx);
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    const Variable idx = ctx->get_saved_variables()[0];
    const int64_t n = ctx->saved_data["num_points"].toInt();
    return {group_points_backward(grad_outputs[0], idx, n), Variable()};
  }
};

at::Tensor group_points_autograd(const at::Tensor& features, const at::Tensor& idx) {
  return GroupPointsFunction::apply(features, idx);
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, Autograd, m) { m.impl("group_points", &group_points_autograd); }

}  // namespace stal3d::ops
