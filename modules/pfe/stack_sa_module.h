#pragma once
// Multi-scale PointNet++ set abstraction over stacked frames (OpenPCDet's StackSAModuleMSG), the
// building block of PV-RCNN's voxel set abstraction: for each scale, the neighbours of each query
// centre within its radius (stal3d::ball_query), their offsets to the centre (and their features),
// a shared MLP of 1x1 Conv2d + BatchNorm2d + ReLU, and a max over the neighbours. The scales'
// outputs are concatenated. State-dict names follow OpenPCDet: mlps.<scale>.<3k> (conv),
// mlps.<scale>.<3k+1> (batch norm).

#include <ATen/core/Tensor.h>
#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/pimpl.h>

#include <vector>

namespace stal3d::nn {

struct StackSAModuleOptions {
  // Feature channels of the grouped points (0: offsets only, as for raw points without features).
  TORCH_ARG(int64_t, in_channels) = 0;
  TORCH_ARG(std::vector<double>, radii);
  TORCH_ARG(std::vector<int64_t>, nsamples);
  // Per scale, the output channels of each MLP layer (the input is in_channels, + 3 with use_xyz).
  TORCH_ARG(std::vector<std::vector<int64_t>>, mlps);
  // Prepend the neighbours' offsets (x, y, z relative to the centre) to their features.
  TORCH_ARG(bool, use_xyz) = true;
};

// Throws naming the field unless there is one radius, nsample and non-empty MLP per scale, the
// radii are positive, the counts and channels positive, and some input (offsets or features) exists.
void validate(const StackSAModuleOptions& options);

// Output channels: the sum of each scale's last MLP width.
int64_t output_channels(const StackSAModuleOptions& options);

//   StackSAModule sa(StackSAModuleOptions().in_channels(16).radii({0.4, 0.8}).nsamples({16, 16})
//                        .mlps({{16, 16}, {16, 16}}));
//   at::Tensor f = sa->forward(voxel_xyz, voxel_cnt, keypoints, keypoint_cnt, voxel_features);  // [M, 32]
class StackSAModuleImpl : public torch::nn::Cloneable<StackSAModuleImpl> {
 public:
  explicit StackSAModuleImpl(StackSAModuleOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  // xyz [N, 3] and xyz_batch_cnt [B]: the points to group; new_xyz [M, 3] and new_xyz_batch_cnt [B]:
  // the query centres; features [N, in_channels] (undefined when in_channels is 0). Returns
  // [M, output_channels].
  at::Tensor forward(const at::Tensor& xyz, const at::Tensor& xyz_batch_cnt, const at::Tensor& new_xyz,
                     const at::Tensor& new_xyz_batch_cnt, const at::Tensor& features = {});

  StackSAModuleOptions options;
  torch::nn::ModuleList mlps{nullptr};
};
TORCH_MODULE(StackSAModule);

}  // namespace stal3d::nn
