#pragma once
// Sparse 3-D convolution (submanifold and strided/regular) as dispatcher ops, the building block of
// SECOND's VoxelBackBone8x. A sparse tensor is features [N, C] plus indices [N, 4] int32
// (b, z, y, x) sorted by (b, z, y, x) without duplicates, a spatial shape (D, H, W) and a batch
// size. A rulebook lists, per kernel offset, the (input row, output row) pairs it connects:
// offset k = (kd * kH + kh) * kW + kw reads input position out * stride - pad + k * dilation
// (cross-correlation, as torch::conv3d and spconv). Weights use the spconv 2.x / OpenPCDet layout
// [Cout, kD, kH, kW, Cin].
#include <ATen/core/Tensor.h>
#include <c10/util/ArrayRef.h>

#include <array>
#include <cstdint>
#include <tuple>
#include <vector>

namespace stal3d::ops {

// Output spatial shape per axis: floor((in + 2 pad - dilation (k - 1) - 1) / stride) + 1.
std::vector<int64_t> sparse_conv_output_shape(c10::IntArrayRef spatial_shape, c10::IntArrayRef kernel_size,
                                              c10::IntArrayRef stride, c10::IntArrayRef padding,
                                              c10::IntArrayRef dilation);

// Builds the rulebook. Submanifold (`subm`): outputs are the input sites, the centre offset is the
// identity and is not stored, kernel sizes must be odd, stride 1. Otherwise an output site exists
// iff its receptive field holds at least one active input; output rows are in (b, z, y, x) order.
// Returns (out_indices [N_out, 4] int32, in_rows [P] int32, out_rows [P] int32,
// offset_splits [K + 1] int64); the pairs of offset k are [offset_splits[k], offset_splits[k + 1]),
// sorted by output row.
std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> sparse_conv_rulebook(
    const at::Tensor& indices, c10::IntArrayRef spatial_shape, int64_t batch_size,
    c10::IntArrayRef kernel_size, c10::IntArrayRef stride, c10::IntArrayRef padding,
    c10::IntArrayRef dilation, bool subm);

// Y[out] = sum over offsets k and pairs (in, out) of X[in] W_k, plus X W_centre for subm.
// Differentiable in features and weight (autograd kernel registered for the op).
//
// `bf16`: the products in BF16 on AVX512-BF16 (float32 features and weight are rounded to BF16
// inside the kernel, the sums and the output stay float32): twice FP32's multiply-adds per
// instruction, 1.4x on VoxelBackBone8x's forward (the gathers and scatters stay as they are). The
// result equals the FP32 op on BF16-rounded inputs up to the order of the sums; the backward then
// computes both gradients the same way. It is an error on a CPU without AVX512-BF16 or for double
// tensors; layers without a BF16 kernel (odd input channels, or output channels other than 16,
// 32, 64 or 128) run in FP32.
at::Tensor sparse_conv(const at::Tensor& features, const at::Tensor& weight, const at::Tensor& in_rows,
                       const at::Tensor& out_rows, const at::Tensor& offset_splits, int64_t num_out,
                       bool subm, bool bf16 = false);

// Inference form with the following per-channel affine map and ReLU fused into the kernel:
// Y = max(sparse_conv(...) * scale + shift, 0) (no max without `relu`); scale and shift are
// [Cout]. This is an eval-mode BatchNorm folded into the layer, so it saves one pass over the
// output and one allocation per layer. No autograd: it refuses inputs that require grad while grad
// mode is on.
at::Tensor sparse_conv_affine(const at::Tensor& features, const at::Tensor& weight, const at::Tensor& in_rows,
                              const at::Tensor& out_rows, const at::Tensor& offset_splits, int64_t num_out,
                              bool subm, const at::Tensor& scale, const at::Tensor& shift, bool relu,
                              bool bf16 = false);

// Gradients of sparse_conv: (grad_features, grad_weight); an entry is undefined when its flag in
// `output_mask` is false. `bf16` as for sparse_conv.
std::tuple<at::Tensor, at::Tensor> sparse_conv_backward(const at::Tensor& grad_out,
                                                        const at::Tensor& features,
                                                        const at::Tensor& weight,
                                                        const at::Tensor& in_rows,
                                                        const at::Tensor& out_rows,
                                                        const at::Tensor& offset_splits, bool subm,
                                                        std::array<bool, 2> output_mask, bool bf16 = false);

}  // namespace stal3d::ops
