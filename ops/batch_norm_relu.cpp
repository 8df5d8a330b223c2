#include "stal3d/ops/batch_norm_relu.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/library.h>

namespace stal3d::ops {

std::tuple<at::Tensor, at::Tensor, at::Tensor> batch_norm_relu(const at::Tensor& features, const at::Tensor& weight,
                                                               const at::Tensor& bias, double eps, bool relu) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("stal3d::batch_norm_relu", "")
          .typed<std::tuple<at::Tensor, at::Tensor, at::Tensor>(const at::Tensor&, const at::Tensor&,
                                                                const at::Tensor&, double, bool)>();
  return op.call(features, weight, bias, eps, relu);
}

std::tuple<at::Tensor, at::Tensor, at::Tensor> batch_norm_relu_backward(
    const at::Tensor& grad_out, const at::Tensor& features, const at::Tensor& output, const at::Tensor& weight,
    const at::Tensor& mean, const at::Tensor& var, double eps, bool relu, std::array<bool, 3> output_mask) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("stal3d::batch_norm_relu_backward", "")
          .typed<std::tuple<at::Tensor, at::Tensor, at::Tensor>(
              const at::Tensor&, const at::Tensor&, const at::Tensor&, const at::Tensor&, const at::Tensor&,
              const at::Tensor&, double, bool, std::array<bool, 3>)>();
  return op.call(grad_out, features, output, weight, mean, var, eps, relu, output_mask);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) {
  m.def("batch_norm_relu(Tensor features, Tensor weight, Tensor bias, float eps, bool relu) -> "
        "(Tensor output, Tensor mean, Tensor var)");
  m.def(
      "batch_norm_relu_backward(Tensor grad_out, Tensor features, Tensor output, Tensor weight, Tensor mean, "
      "Tensor var, float eps, bool relu, bool[3] output_mask) -> (Tensor, Tensor, Tensor)");
}

}  // namespace stal3d::ops
