#pragma once
// PV-RCNN's voxel set abstraction (OpenPCDet's VoxelSetAbstraction, pv_rcnn.yaml's PFE block):
// keypoints by furthest point sampling of each frame's raw points, then, for each keypoint, the BEV
// map read bilinearly at its position, a set abstraction over the raw points and one over the
// voxel centres of each chosen sparse stage, concatenated and fused by Linear + BatchNorm1d + ReLU.
// State-dict names follow OpenPCDet: SA_layers.<i> (the voxel stages, in order), SA_rawpoints,
// vsa_point_feature_fusion.{0,1}.

#include <ATen/core/Tensor.h>
#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include <vector>

#include "stal3d/modules/backbones_3d/voxel_backbone8x.h"
#include "stal3d/modules/pfe/stack_sa_module.h"

namespace stal3d::nn {

// One voxel stage as a feature source: which stage (1..4 = x_conv1..x_conv4), its stride over the
// voxel grid, and the set abstraction over its voxel centres (in_channels = the stage's channels).
struct VsaVoxelSource {
  int64_t stage = 1;
  int64_t downsample = 1;
  StackSAModuleOptions sa;
};

struct VoxelSetAbstractionOptions {
  // pv_rcnn.yaml's x_conv1..x_conv4 layers over VoxelBackBone8x's 16 / 32 / 64 / 64 channels.
  static std::vector<VsaVoxelSource> default_voxel_sources();

  VoxelSetAbstractionOptions(std::vector<double> voxel_size, std::vector<double> point_cloud_range)
      : voxel_size_(std::move(voxel_size)), point_cloud_range_(std::move(point_cloud_range)) {}
  TORCH_ARG(std::vector<double>, voxel_size);
  TORCH_ARG(std::vector<double>, point_cloud_range);
  TORCH_ARG(int64_t, num_keypoints) = 2048;
  TORCH_ARG(int64_t, num_output_features) = 128;
  // BEV source: the channels of the height-compressed map (0: not read) and its stride over the grid.
  TORCH_ARG(int64_t, bev_channels) = 256;
  TORCH_ARG(int64_t, bev_stride) = 8;
  // Raw-point source (set abstraction over the points; in_channels = features beyond x, y, z).
  TORCH_ARG(bool, use_raw_points) = true;
  TORCH_ARG(StackSAModuleOptions, raw_points) =
      StackSAModuleOptions().in_channels(1).radii({0.4, 0.8}).nsamples({16, 16}).mlps({{16, 16}, {16, 16}});
  TORCH_ARG(std::vector<VsaVoxelSource>, voxel_sources) = default_voxel_sources();
};

// Throws naming the field unless the grid and range are 3 + 6 values, the counts positive, the
// stages in 1..4 with a positive stride, and at least one source is read.
void validate(const VoxelSetAbstractionOptions& options);

struct VsaInput {
  at::Tensor points;                        // [N, 1 + 3 + C] (batch index, x, y, z, features)
  int64_t batch_size = 1;
  const VoxelBackBone8xFeatures* voxels = nullptr;  // needed when voxel_sources is not empty
  at::Tensor bev;                           // [B, bev_channels, H, W] (needed when bev_channels > 0)
};

struct VsaOutput {
  at::Tensor point_coords;                  // [B * K, 4] (batch index, x, y, z), frame by frame
  at::Tensor point_features_before_fusion;  // [B * K, sum of the sources' channels]
  at::Tensor point_features;                // [B * K, num_output_features]
};

//   VoxelSetAbstraction vsa(VoxelSetAbstractionOptions({0.05, 0.05, 0.1}, {0, -40, -3, 70.4, 40, 1}));
//   VsaOutput k = vsa->forward({points, batch_size, &backbone_features, spatial_features});
class VoxelSetAbstractionImpl : public torch::nn::Cloneable<VoxelSetAbstractionImpl> {
 public:
  explicit VoxelSetAbstractionImpl(VoxelSetAbstractionOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  VsaOutput forward(const VsaInput& input);
  // Channels of point_features_before_fusion.
  int64_t fused_input_channels() const;

  VoxelSetAbstractionOptions options;
  torch::nn::ModuleList SA_layers{nullptr};
  StackSAModule SA_rawpoints{nullptr};
  torch::nn::Sequential vsa_point_feature_fusion{nullptr};
};
TORCH_MODULE(VoxelSetAbstraction);

}  // namespace stal3d::nn
