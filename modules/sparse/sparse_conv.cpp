#include "stal3d/modules/sparse/sparse_conv.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>

#include <cmath>
#include <ostream>

#include "stal3d/modules/common/precision.h"
#include "stal3d/ops/sparse_conv.h"

namespace stal3d::nn {

template <typename Derived, bool Subm>
void SparseConvImplBase<Derived, Subm>::reset() {
  TORCH_CHECK(options.in_channels() > 0 && options.out_channels() > 0,
              "SparseConvOptions: in_channels and out_channels must be positive, got ", options.in_channels(), " and ",
              options.out_channels());
  const auto& k = *options.kernel_size();
  weight = this->register_parameter(
      "weight", at::empty({options.out_channels(), k[0], k[1], k[2], options.in_channels()}));
  if (options.bias()) {
    bias = this->register_parameter("bias", at::empty({options.out_channels()}));
  } else {
    bias = at::Tensor();
  }
  reset_parameters();
}

template <typename Derived, bool Subm>
void SparseConvImplBase<Derived, Subm>::reset_parameters() {
  // spconv's default: kaiming_uniform(a = sqrt 5) with fan_in = Cin * kernel volume, i.e.
  // U(-1/sqrt(fan_in), 1/sqrt(fan_in)); the same bound for the bias.
  const auto& k = *options.kernel_size();
  const double fan_in = static_cast<double>(options.in_channels() * k[0] * k[1] * k[2]);
  const double bound = 1.0 / std::sqrt(fan_in);
  torch::NoGradGuard no_grad;
  weight.uniform_(-bound, bound);
  if (bias.defined()) bias.uniform_(-bound, bound);
}

template <typename Derived, bool Subm>
void SparseConvImplBase<Derived, Subm>::pretty_print(std::ostream& stream) const {
  stream << "stal3d::nn::" << (Subm ? "SubMConv3d" : "SparseConv3d") << "(" << options.in_channels() << ", "
         << options.out_channels() << ", kernel_size=" << options.kernel_size() << ", stride=" << options.stride()
         << ", padding=" << options.padding() << ", indice_key=" << options.indice_key() << ")";
}

template <typename Derived, bool Subm>
const Rulebook& SparseConvImplBase<Derived, Subm>::rulebook_for(const SparseTensor& input, Rulebook& built) const {
  TORCH_CHECK(input.channels() == options.in_channels(), (Subm ? "SubMConv3d" : "SparseConv3d"), "(",
              options.indice_key(), "): input has ", input.channels(), " channels, expected ",
              options.in_channels());
  const std::vector<int64_t> kernel(options.kernel_size()->begin(), options.kernel_size()->end());
  const std::vector<int64_t> stride(options.stride()->begin(), options.stride()->end());
  const std::vector<int64_t> padding(options.padding()->begin(), options.padding()->end());
  const std::vector<int64_t> dilation(options.dilation()->begin(), options.dilation()->end());
  std::vector<int64_t> geometry = kernel;
  geometry.insert(geometry.end(), stride.begin(), stride.end());
  geometry.insert(geometry.end(), padding.begin(), padding.end());
  geometry.insert(geometry.end(), dilation.begin(), dilation.end());
  geometry.push_back(Subm ? 1 : 0);

  const Rulebook* rb = nullptr;
  const std::string& key = options.indice_key();
  if (!key.empty()) {
    auto it = input.rulebooks->find(key);
    if (it != input.rulebooks->end()) {
      TORCH_CHECK(it->second.geometry == geometry, "indice_key '", key,
                  "' is shared by layers of different kernel/stride/padding/dilation");
      TORCH_CHECK(it->second.input_sites == input.indices.unsafeGetTensorImpl(), "indice_key '", key,
                  "' is reused on different input sites");
      rb = &it->second;
    }
  }
  if (rb == nullptr) {
    auto [out_indices, in_rows, out_rows, splits] = ops::sparse_conv_rulebook(
        input.indices, input.spatial_shape, input.batch_size, kernel, stride, padding, dilation, Subm);
    built = Rulebook{out_indices, in_rows, out_rows, splits,
                     Subm ? input.spatial_shape
                          : ops::sparse_conv_output_shape(input.spatial_shape, kernel, stride, padding, dilation),
                     geometry, input.indices.unsafeGetTensorImpl()};
    if (!key.empty()) {
      rb = &input.rulebooks->emplace(key, std::move(built)).first->second;
    } else {
      rb = &built;
    }
  }
  return *rb;
}

template <typename Derived, bool Subm>
SparseTensor SparseConvImplBase<Derived, Subm>::output(const SparseTensor& input, const Rulebook& rb,
                                                       at::Tensor features) const {
  SparseTensor result;
  result.features = std::move(features);
  result.indices = rb.out_indices;
  result.spatial_shape = rb.out_shape;
  result.batch_size = input.batch_size;
  result.rulebooks = input.rulebooks;
  return result;
}

template <typename Derived, bool Subm>
SparseTensor SparseConvImplBase<Derived, Subm>::forward(const SparseTensor& input) {
  Rulebook scratch;
  const Rulebook& rb = rulebook_for(input, scratch);
  // Inside a BF16 scope the products run in BF16 (the tensors stay FP32: ops/sparse_conv.h).
  at::Tensor out = ops::sparse_conv(input.features, weight, rb.in_rows, rb.out_rows, rb.offset_splits,
                                    rb.out_indices.size(0), Subm, bf16_autocast_active());
  if (bias.defined()) out = out + bias;
  return output(input, rb, out);
}

template <typename Derived, bool Subm>
SparseTensor SparseConvImplBase<Derived, Subm>::forward_affine(const SparseTensor& input, const at::Tensor& scale,
                                                               const at::Tensor& shift, bool relu) {
  Rulebook scratch;
  const Rulebook& rb = rulebook_for(input, scratch);
  // (conv + bias) * scale + shift = conv * scale + (bias * scale + shift).
  const at::Tensor folded_shift = bias.defined() ? shift + bias * scale : shift;
  return output(input, rb,
                ops::sparse_conv_affine(input.features, weight, rb.in_rows, rb.out_rows, rb.offset_splits,
                                        rb.out_indices.size(0), Subm, scale, folded_shift, relu,
                                        bf16_autocast_active()));
}

template class SparseConvImplBase<SubMConv3dImpl, true>;
template class SparseConvImplBase<SparseConv3dImpl, false>;

}  // namespace stal3d::nn
