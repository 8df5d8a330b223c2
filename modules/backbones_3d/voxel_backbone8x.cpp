#include "stal3d/modules/backbones_3d/voxel_backbone8x.h"

#include <ATen/core/grad_mode.h>
#include <c10/util/Exception.h>

#include "stal3d/ops/sparse_conv.h"

namespace stal3d::nn {

void SparseBlockImpl::reset() {
  if (subm) {
    conv = torch::nn::AnyModule(SubMConv3d(conv_options));
  } else {
    conv = torch::nn::AnyModule(SparseConv3d(conv_options));
  }
  register_module("0", conv.ptr());
  norm = register_module("1", SparseBatchNorm(SparseBatchNormOptions(conv_options.out_channels())));
}

SparseTensor SparseBlockImpl::forward(const SparseTensor& x) {
  // Inference: the eval-mode BatchNorm and the ReLU run inside the convolution kernel, which saves
  // two passes over every layer's output (about 10% of the backbone's forward).
  if (!is_training() && !at::GradMode::is_enabled()) {
    const auto [scale, shift] = norm->eval_affine();
    if (auto* m = conv.ptr()->as<SubMConv3dImpl>()) return m->forward_affine(x, scale, shift, norm->options.relu());
    if (auto* m = conv.ptr()->as<SparseConv3dImpl>()) return m->forward_affine(x, scale, shift, norm->options.relu());
  }
  return norm->forward(conv.forward<SparseTensor>(x));
}

namespace {

SparseConvOptions subm3(int64_t in, int64_t out, const char* key) {
  return SparseConvOptions(in, out, 3).padding(1).indice_key(key);
}

SparseConvOptions down3(int64_t in, int64_t out, torch::ExpandingArray<3> padding, const char* key) {
  return SparseConvOptions(in, out, 3).stride(2).padding(padding).indice_key(key);
}

}  // namespace

void VoxelBackBone8xImpl::reset() {
  const auto& c = options.channels();
  TORCH_CHECK(c.size() == 4, "VoxelBackBone8xOptions.channels must have 4 entries (conv1..conv4), got ", c.size());
  TORCH_CHECK(options.sparse_shape().size() == 3, "VoxelBackBone8xOptions.sparse_shape must be (D, H, W)");
  TORCH_CHECK(options.input_channels() > 0 && options.out_channels() > 0,
              "VoxelBackBone8xOptions: channel counts must be positive");
  conv_input = register_module("conv_input", SparseBlock(subm3(options.input_channels(), c[0], "subm1"), true));
  conv1 = register_module("conv1", torch::nn::ModuleList(SparseBlock(subm3(c[0], c[0], "subm1"), true)));
  conv2 = register_module("conv2", torch::nn::ModuleList(SparseBlock(down3(c[0], c[1], 1, "spconv2"), false),
                                                         SparseBlock(subm3(c[1], c[1], "subm2"), true),
                                                         SparseBlock(subm3(c[1], c[1], "subm2"), true)));
  conv3 = register_module("conv3", torch::nn::ModuleList(SparseBlock(down3(c[1], c[2], 1, "spconv3"), false),
                                                         SparseBlock(subm3(c[2], c[2], "subm3"), true),
                                                         SparseBlock(subm3(c[2], c[2], "subm3"), true)));
  // conv4 does not pad z: [11, ., .] -> [5, ., .] (OpenPCDet's padding (0, 1, 1)).
  conv4 = register_module("conv4", torch::nn::ModuleList(
                                       SparseBlock(down3(c[2], c[3], torch::ExpandingArray<3>({0, 1, 1}), "spconv4"), false),
                                       SparseBlock(subm3(c[3], c[3], "subm4"), true),
                                       SparseBlock(subm3(c[3], c[3], "subm4"), true)));
  conv_out = register_module(
      "conv_out", SparseBlock(SparseConvOptions(c[3], options.out_channels(), torch::ExpandingArray<3>({3, 1, 1}))
                                  .stride(torch::ExpandingArray<3>({2, 1, 1}))
                                  .padding(torch::ExpandingArray<3>({options.last_pad(), 0, 0}))
                                  .indice_key("spconv_down2"),
                              false));
}

SparseTensor VoxelBackBone8xImpl::forward(const SparseTensor& voxels) { return forward_multi_scale(voxels).out; }

VoxelBackBone8xFeatures VoxelBackBone8xImpl::forward_multi_scale(const SparseTensor& voxels) {
  TORCH_CHECK(voxels.spatial_shape == options.sparse_shape(), "VoxelBackBone8x: input spatial shape does not match "
              "the configured sparse_shape");
  VoxelBackBone8xFeatures f;
  SparseTensor x = conv_input->forward(voxels);
  SparseTensor* outputs[] = {&f.x_conv1, &f.x_conv2, &f.x_conv3, &f.x_conv4};
  int stage_index = 0;
  for (auto* stage : {&conv1, &conv2, &conv3, &conv4}) {
    for (const auto& block : **stage) x = block->as<SparseBlock>()->forward(x);
    *outputs[stage_index++] = x;
  }
  f.out = conv_out->forward(x);
  return f;
}

std::vector<int64_t> VoxelBackBone8xImpl::output_shape() const {
  std::vector<int64_t> s = options.sparse_shape();
  const std::vector<int64_t> k3{3, 3, 3}, s2{2, 2, 2}, d1{1, 1, 1};
  s = ops::sparse_conv_output_shape(s, k3, s2, {1, 1, 1}, d1);
  s = ops::sparse_conv_output_shape(s, k3, s2, {1, 1, 1}, d1);
  s = ops::sparse_conv_output_shape(s, k3, s2, {0, 1, 1}, d1);
  return ops::sparse_conv_output_shape(s, {3, 1, 1}, {2, 1, 1}, {options.last_pad(), 0, 0}, d1);
}

}  // namespace stal3d::nn
