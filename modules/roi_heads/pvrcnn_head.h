#pragma once
// PV-RCNN's second stage (OpenPCDet's PVRCNNHead, pv_rcnn.yaml's ROI_HEAD): RoI-grid pooling of the
// keypoint features (a 6 x 6 x 6 grid in each RoI, each grid point a set abstraction over the
// keypoints around it, the keypoints' fused features weighted by their predicted foreground
// score), a shared Conv1d stack over the flattened grid, then a confidence branch and a box
// refinement branch (residuals in the RoI's frame). State-dict names follow OpenPCDet:
// roi_grid_pool_layer, shared_fc_layer, cls_layers, reg_layers.

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>
#include <c10/util/Optional.h>
#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include <vector>

#include "stal3d/modules/pfe/stack_sa_module.h"

namespace stal3d::nn {

struct PVRCNNHeadOptions {
  // Channels of the keypoint features the grid pools (the voxel set abstraction's output).
  TORCH_ARG(int64_t, input_channels) = 128;
  TORCH_ARG(int64_t, grid_size) = 6;
  TORCH_ARG(std::vector<double>, pool_radii) = std::vector<double>{0.8, 1.6};
  TORCH_ARG(std::vector<int64_t>, pool_nsamples) = std::vector<int64_t>{16, 16};
  TORCH_ARG(std::vector<std::vector<int64_t>>, pool_mlps) = std::vector<std::vector<int64_t>>{{64, 64}, {64, 64}};
  TORCH_ARG(std::vector<int64_t>, shared_fc) = std::vector<int64_t>{256, 256};
  TORCH_ARG(std::vector<int64_t>, cls_fc) = std::vector<int64_t>{256, 256};
  TORCH_ARG(std::vector<int64_t>, reg_fc) = std::vector<int64_t>{256, 256};
  TORCH_ARG(double, dropout) = 0.3;
  TORCH_ARG(int64_t, code_size) = 7;
  // 1: class-agnostic confidence and residuals (pv_rcnn.yaml).
  TORCH_ARG(int64_t, num_class) = 1;
};

// Throws naming the field unless the grid, channels, widths and counts are positive and the pool
// has one radius, nsample and MLP per scale.
void validate(const PVRCNNHeadOptions& options);

// Grid points of each RoI rois [N, 7] in world coordinates: cell centres of a grid x grid x grid
// lattice over the box, x index slowest (OpenPCDet's dense grid order), rotated by the heading and
// moved to the centre. Returns [N, grid^3, 3].
at::Tensor roi_grid_points(const at::Tensor& rois, int64_t grid_size);

struct PVRCNNHeadOutput {
  at::Tensor cls_logits;     // [B, R, num_class] confidence logits (the IoU-guided score)
  at::Tensor box_residuals;  // [B, R, code_size * num_class] residuals in each RoI's frame
};

//   PVRCNNHead head(PVRCNNHeadOptions());
//   auto out = head->forward(rois, vsa.point_coords, vsa.point_features, point_scores);
class PVRCNNHeadImpl : public torch::nn::Cloneable<PVRCNNHeadImpl> {
 public:
  explicit PVRCNNHeadImpl(PVRCNNHeadOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  // rois [B, R, 7]; keypoints [B * K, 4] (batch index, x, y, z), frame by frame; point_features
  // [B * K, input_channels]; point_scores [B * K] (the keypoint weights; undefined: all 1).
  // Dropout (training) draws from `generator`, LibTorch's global one when none is given.
  PVRCNNHeadOutput forward(const at::Tensor& rois, const at::Tensor& keypoints, const at::Tensor& point_features,
                           const at::Tensor& point_scores = {},
                           const c10::optional<at::Generator>& generator = c10::nullopt);
  // The pooled grid features [B * R, grid^3, pooled channels] (the head's first step).
  at::Tensor pool(const at::Tensor& rois, const at::Tensor& keypoints, const at::Tensor& point_features,
                  const at::Tensor& point_scores = {});

  PVRCNNHeadOptions options;
  StackSAModule roi_grid_pool_layer{nullptr};
  torch::nn::Sequential shared_fc_layer{nullptr}, cls_layers{nullptr}, reg_layers{nullptr};
};
TORCH_MODULE(PVRCNNHead);

}  // namespace stal3d::nn
