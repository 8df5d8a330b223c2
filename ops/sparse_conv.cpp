#include "stal3d/ops/sparse_conv.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <ATen/core/grad_mode.h>
#include <c10/util/Exception.h>
#include <torch/library.h>

namespace stal3d::ops {

std::vector<int64_t> sparse_conv_output_shape(c10::IntArrayRef spatial_shape, c10::IntArrayRef kernel_size,
                                              c10::IntArrayRef stride, c10::IntArrayRef padding,
                                              c10::IntArrayRef dilation) {
  for (const auto& [name, v] : {std::pair<const char*, c10::IntArrayRef>{"spatial_shape", spatial_shape},
                                {"kernel_size", kernel_size}, {"stride", stride}, {"padding", padding},
                                {"dilation", dilation}}) {
    TORCH_CHECK(v.size() == 3, "stal3d::sparse_conv: ", name, " must have 3 values (z, y, x), got ", v.size());
  }
  std::vector<int64_t> out(3);
  for (int a = 0; a < 3; ++a) {
    TORCH_CHECK(spatial_shape[a] > 0 && kernel_size[a] > 0 && stride[a] > 0 && padding[a] >= 0 && dilation[a] > 0,
                "stal3d::sparse_conv: axis ", a, " needs spatial_shape, kernel_size, stride, dilation > 0 and "
                "padding >= 0, got shape ", spatial_shape[a], ", kernel ", kernel_size[a], ", stride ", stride[a],
                ", padding ", padding[a], ", dilation ", dilation[a]);
    const int64_t span = dilation[a] * (kernel_size[a] - 1) + 1;
    const int64_t padded = spatial_shape[a] + 2 * padding[a];
    TORCH_CHECK(padded >= span, "stal3d::sparse_conv: kernel extent ", span, " exceeds the padded size ",
                padded, " on axis ", a);
    out[a] = (padded - span) / stride[a] + 1;
  }
  return out;
}

std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> sparse_conv_rulebook(
    const at::Tensor& indices, c10::IntArrayRef spatial_shape, int64_t batch_size,
    c10::IntArrayRef kernel_size, c10::IntArrayRef stride, c10::IntArrayRef padding,
    c10::IntArrayRef dilation, bool subm) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("stal3d::sparse_conv_rulebook", "")
          .typed<std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor>(
              const at::Tensor&, c10::IntArrayRef, int64_t, c10::IntArrayRef, c10::IntArrayRef,
              c10::IntArrayRef, c10::IntArrayRef, bool)>();
  return op.call(indices, spatial_shape, batch_size, kernel_size, stride, padding, dilation, subm);
}

at::Tensor sparse_conv(const at::Tensor& features, const at::Tensor& weight, const at::Tensor& in_rows,
                       const at::Tensor& out_rows, const at::Tensor& offset_splits, int64_t num_out,
                       bool subm, bool bf16) {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("stal3d::sparse_conv", "")
                             .typed<at::Tensor(const at::Tensor&, const at::Tensor&, const at::Tensor&,
                                               const at::Tensor&, const at::Tensor&, int64_t, bool, bool)>();
  return op.call(features, weight, in_rows, out_rows, offset_splits, num_out, subm, bf16);
}

at::Tensor sparse_conv_affine(const at::Tensor& features, const at::Tensor& weight, const at::Tensor& in_rows,
                              const at::Tensor& out_rows, const at::Tensor& offset_splits, int64_t num_out,
                              bool subm, const at::Tensor& scale, const at::Tensor& shift, bool relu, bool bf16) {
  TORCH_CHECK(!at::GradMode::is_enabled() ||
                  !(features.requires_grad() || weight.requires_grad() || scale.requires_grad() ||
                    shift.requires_grad()),
              "stal3d::sparse_conv_affine is inference only (no autograd); call it under torch::NoGradGuard "
              "or use sparse_conv followed by the normalisation");
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("stal3d::sparse_conv_affine", "")
          .typed<at::Tensor(const at::Tensor&, const at::Tensor&, const at::Tensor&, const at::Tensor&,
                            const at::Tensor&, int64_t, bool, const at::Tensor&, const at::Tensor&, bool, bool)>();
  return op.call(features, weight, in_rows, out_rows, offset_splits, num_out, subm, scale, shift, relu, bf16);
}

std::tuple<at::Tensor, at::Tensor> sparse_conv_backward(const at::Tensor& grad_out,
                                                        const at::Tensor& features,
                                                        const at::Tensor& weight,
                                                        const at::Tensor& in_rows,
                                                        const at::Tensor& out_rows,
                                                        const at::Tensor& offset_splits, bool subm,
                                                        std::array<bool, 2> output_mask, bool bf16) {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("stal3d::sparse_conv_backward", "")
          .typed<std::tuple<at::Tensor, at::Tensor>(const at::Tensor&, const at::Tensor&, const at::Tensor&,
                                                    const at::Tensor&, const at::Tensor&, const at::Tensor&,
                                                    bool, std::array<bool, 2>, bool)>();
  return op.call(grad_out, features, weight, in_rows, out_rows, offset_splits, subm, output_mask, bf16);
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) {
  m.def(
      "sparse_conv_rulebook(Tensor indices, int[] spatial_shape, int batch_size, int[] kernel_size, "
      "int[] stride, int[] padding, int[] dilation, bool subm) -> (Tensor out_indices, Tensor in_rows, "
      "Tensor out_rows, Tensor offset_splits)");
  m.def(
      "sparse_conv(Tensor features, Tensor weight, Tensor in_rows, Tensor out_rows, Tensor offset_splits, "
      "int num_out, bool subm, bool bf16=False) -> Tensor");
  m.def(
      "sparse_conv_affine(Tensor features, Tensor weight, Tensor in_rows, Tensor out_rows, "
      "Tensor offset_splits, int num_out, bool subm, Tensor scale, Tensor shift, bool relu, "
      "bool bf16=False) -> Tensor");
  m.def(
      "sparse_conv_backward(Tensor grad_out, Tensor features, Tensor weight, Tensor in_rows, "
      "Tensor out_rows, Tensor offset_splits, bool subm, bool[2] output_mask, bool bf16=False) -> (Tensor, Tensor)");
}

}  // namespace stal3d::ops
