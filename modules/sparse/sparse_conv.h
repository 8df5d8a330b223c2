#pragma once
// SubMConv3d and SparseConv3d: torch::nn modules over stal3d::sparse_conv, with spconv's
// semantics (submanifold layers keep the input sites; strided layers create an output site wherever
// the receptive field holds an active input) and its weight layout [Cout, kD, kH, kW, Cin], so
// spconv 2.x / OpenPCDet weights load unchanged.

#include <torch/arg.h>
#include <torch/expanding_array.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

#include <string>

#include "stal3d/modules/sparse/sparse_tensor.h"

namespace stal3d::nn {

struct SparseConvOptions {
  SparseConvOptions(int64_t in_channels, int64_t out_channels, torch::ExpandingArray<3> kernel_size)
      : in_channels_(in_channels), out_channels_(out_channels), kernel_size_(kernel_size) {}
  TORCH_ARG(int64_t, in_channels);
  TORCH_ARG(int64_t, out_channels);
  TORCH_ARG(torch::ExpandingArray<3>, kernel_size);
  TORCH_ARG(torch::ExpandingArray<3>, stride) = 1;
  TORCH_ARG(torch::ExpandingArray<3>, padding) = 0;
  TORCH_ARG(torch::ExpandingArray<3>, dilation) = 1;
  TORCH_ARG(bool, bias) = false;
  // Layers with the same key share one rulebook per forward ("subm1", "spconv2", ...); empty = none.
  TORCH_ARG(std::string, indice_key) = "";
};

// The shared implementation; `Subm` selects submanifold semantics.
template <typename Derived, bool Subm>
class SparseConvImplBase : public torch::nn::Cloneable<Derived> {
 public:
  explicit SparseConvImplBase(SparseConvOptions options) : options(std::move(options)) { reset(); }

  void reset() override;
  void reset_parameters();
  void pretty_print(std::ostream& stream) const override;
  // Inside an nn::LowerPrecisionScope of kBFloat16 (precision.h) the products run in BF16, the
  // features stay FP32.
  SparseTensor forward(const SparseTensor& input);
  // Inference only (no grad): max(conv(input) * scale + shift, 0) per output channel in one kernel
  // pass (no max without `relu`); the layer's bias, if any, is added before the scale.
  SparseTensor forward_affine(const SparseTensor& input, const at::Tensor& scale, const at::Tensor& shift,
                              bool relu);

  SparseConvOptions options;
  at::Tensor weight;  // [Cout, kD, kH, kW, Cin]
  at::Tensor bias;    // [Cout] or undefined

 private:
  // The rulebook of this layer for `input`: from the input's cache under indice_key, or built (and
  // cached when the layer has a key; else kept in `scratch`).
  const Rulebook& rulebook_for(const SparseTensor& input, Rulebook& scratch) const;
  SparseTensor output(const SparseTensor& input, const Rulebook& rb, at::Tensor features) const;
};

// Submanifold convolution: output sites = input sites.
//   SubMConv3d conv(SparseConvOptions(16, 16, 3).padding(1).indice_key("subm1"));
class SubMConv3dImpl : public SparseConvImplBase<SubMConv3dImpl, true> {
 public:
  using SparseConvImplBase::SparseConvImplBase;
};
TORCH_MODULE(SubMConv3d);

// Regular (strided) sparse convolution.
//   SparseConv3d down(SparseConvOptions(16, 32, 3).stride(2).padding(1).indice_key("spconv2"));
class SparseConv3dImpl : public SparseConvImplBase<SparseConv3dImpl, false> {
 public:
  using SparseConvImplBase::SparseConvImplBase;
};
TORCH_MODULE(SparseConv3d);

extern template class SparseConvImplBase<SubMConv3dImpl, true>;
extern template class SparseConvImplBase<SparseConv3dImpl, false>;

}  // namespace stal3d::nn
