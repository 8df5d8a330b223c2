#pragma once
// The single-stage part SECOND-IoU and PV-RCNN share: MeanVFE -> VoxelBackBone8x ->
// HeightCompression -> BaseBEVBackbone -> AnchorHeadSingle, and in training the anchor head's
// per-sample losses and the RoIs sampled for the second stage. Each detector registers these
// parts under OpenPCDet's names (vfe, backbone_3d, map_to_bev, backbone_2d, dense_head) and adds
// its own second stage.

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>

#include <string>
#include <vector>

#include "stal3d/modules/backbones_2d/base_bev_backbone.h"
#include "stal3d/modules/backbones_2d/height_compression.h"
#include "stal3d/modules/backbones_3d/mean_vfe.h"
#include "stal3d/modules/backbones_3d/voxel_backbone8x.h"
#include "stal3d/modules/dense_heads/anchor_head_single.h"
#include "stal3d/modules/detectors/detector.h"
#include "stal3d/modules/detectors/second_iou_options.h"

namespace stal3d::nn {

// (x, y, z) voxel grid size of the options; the sparse shape is (z + 1, y, x).
std::vector<int64_t> trunk_grid_size(const SecondIoUOptions& options);

struct AnchorTrunkOutput {
  at::Tensor voxel_features;        // [V, C] the VFE's output
  VoxelBackBone8xFeatures encoded;  // the sparse backbone's four stages and its output
  at::Tensor dense;                 // [B, C', H, W] the height-compressed map
  at::Tensor bev;                   // [B, C'', H, W] the BEV backbone's output (the heads read it)
  AnchorHeadOutput head;
  at::Tensor boxes;                 // [B, N, 7] decoded anchor boxes
};

struct TrunkTraining {
  SampleLosses anchor;  // cls, loc, dir per sample (iou zeros: the second stage fills it)
  SampledRois rois;     // the second stage's training RoIs
};

// A detector built on the trunk: the five parts as public members under their OpenPCDet names, the
// class names of its anchors, and the trunk's steps for the forward of a derived detector.
// SecondIoUImpl and PVRCNNImpl add their second stages.
class AnchorTrunkDetectorImpl : public DetectorImpl {
 public:
  std::vector<std::string> class_names() const override;

  MeanVFE vfe{nullptr};
  VoxelBackBone8x backbone_3d{nullptr};
  HeightCompression map_to_bev{nullptr};
  BaseBEVBackbone backbone_2d{nullptr};
  AnchorHeadSingle dense_head{nullptr};

 protected:
  explicit AnchorTrunkDetectorImpl(std::string name) : DetectorImpl(std::move(name)) {}
  // Builds and registers the parts (first, so they lead the state dict as in OpenPCDet). Throws
  // unless the x/y grid is divisible by the BEV stride 8.
  void register_trunk(const SecondIoUOptions& options);

  // The forward up to the decoded anchor boxes, with the stage marks and (training) the backward
  // boundaries SECOND-IoU's benchmarks report.
  AnchorTrunkOutput run_trunk(const Batch& batch, const SecondIoUOptions& options);
  // The detector output's BEV map and anchor head fields (what the adversarial parts read).
  DetectorOutput trunk_output(const AnchorTrunkOutput& forward) const;
  // Training: anchor targets and the anchor head's per-sample losses, then the training proposals
  // (without gradients) and the sampled RoIs.
  TrunkTraining train_trunk(const AnchorTrunkOutput& forward, const Batch& batch, const SecondIoUOptions& options);
};

}  // namespace stal3d::nn
