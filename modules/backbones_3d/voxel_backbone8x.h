#pragma once
// VoxelBackBone8x (SECOND's sparse 3-D backbone, OpenPCDet spconv_backbone.py): a submanifold stem,
// three stride-2 stages of one strided conv + two submanifold convs, and conv_out, which halves z
// once more, each conv followed by BatchNorm1d(eps 1e-3, momentum 0.01) + ReLU. Output stride 8
// in x/y. Channels come from the options; the defaults are OpenPCDet's 16/16/32/64/64 -> 128.

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/any.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/pimpl.h>

#include <vector>

#include "stal3d/modules/sparse/sparse_batch_norm.h"
#include "stal3d/modules/sparse/sparse_conv.h"

namespace stal3d::nn {

// conv -> BN -> ReLU, with OpenPCDet's child names ("0" conv, "1" norm).
class SparseBlockImpl : public torch::nn::Cloneable<SparseBlockImpl> {
 public:
  SparseBlockImpl(SparseConvOptions conv, bool subm) : conv_options(std::move(conv)), subm(subm) { reset(); }
  void reset() override;
  SparseTensor forward(const SparseTensor& x);

  SparseConvOptions conv_options;
  bool subm;
  torch::nn::AnyModule conv;
  SparseBatchNorm norm{nullptr};
};
TORCH_MODULE(SparseBlock);

struct VoxelBackBone8xOptions {
  VoxelBackBone8xOptions(int64_t input_channels, std::vector<int64_t> sparse_shape)
      : input_channels_(input_channels), sparse_shape_(std::move(sparse_shape)) {}
  TORCH_ARG(int64_t, input_channels);
  // (D, H, W) = (grid z + 1, grid y, grid x), as OpenPCDet pads z by one.
  TORCH_ARG(std::vector<int64_t>, sparse_shape);
  // Output channels of conv_input/conv1, conv2, conv3, conv4.
  TORCH_ARG(std::vector<int64_t>, channels) = std::vector<int64_t>{16, 32, 64, 64};
  TORCH_ARG(int64_t, out_channels) = 128;
  // z padding of conv_out (OpenPCDet's last_pad).
  TORCH_ARG(int64_t, last_pad) = 0;
};

// Every stage's output, for heads that read the multi-scale voxel features (PV-RCNN's voxel set
// abstraction reads x_conv1..x_conv4 at strides 1, 2, 4, 8).
struct VoxelBackBone8xFeatures {
  SparseTensor x_conv1, x_conv2, x_conv3, x_conv4, out;
};

//   VoxelBackBone8x net(VoxelBackBone8xOptions(4, {41, 1600, 1408}));
//   SparseTensor out = net->forward(SparseTensor::from_unsorted(features, coords, {41, 1600, 1408}, 1));
class VoxelBackBone8xImpl : public torch::nn::Cloneable<VoxelBackBone8xImpl> {
 public:
  explicit VoxelBackBone8xImpl(VoxelBackBone8xOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  SparseTensor forward(const SparseTensor& voxels);
  VoxelBackBone8xFeatures forward_multi_scale(const SparseTensor& voxels);

  // Output spatial shape (D', H', W') for the configured input shape.
  std::vector<int64_t> output_shape() const;

  VoxelBackBone8xOptions options;
  SparseBlock conv_input{nullptr}, conv_out{nullptr};
  torch::nn::ModuleList conv1{nullptr}, conv2{nullptr}, conv3{nullptr}, conv4{nullptr};
};
TORCH_MODULE(VoxelBackBone8x);

}  // namespace stal3d::nn
