#pragma once
// PV-RCNN (Shi et al., CVPR 2020; OpenPCDet's PVRCNN with the DA configs of the ST3D code base) as
// an nn::Detector: SECOND-IoU's single-stage part (MeanVFE -> VoxelBackBone8x -> HeightCompression
// -> BaseBEVBackbone -> AnchorHeadSingle), then the voxel set abstraction (keypoints from the raw
// points with features from the BEV map, the raw points and sparse stages), the predicted keypoint
// weighting and the RoI-grid pooling head that refines the proposals and scores them by an
// IoU-guided confidence. State-dict names follow OpenPCDet (vfe, backbone_3d, map_to_bev, pfe,
// backbone_2d, dense_head, point_head, roi_head), with SECOND-IoU's map_to_bev for the compression.
//
// Loss terms (DomainLossTerms): the anchor head's cls / loc / dir as SECOND-IoU's; the refinement
// confidence in `iou` (it takes the IoU head's place); point_cls, refine_loc and refine_corner for
// the keypoint segmentation and the refinement. The loss composer weighs them, with STAL3D's Scale
// Filtering Module applied to the refinement as to the anchor regression (loss_composer.h): the
// size residuals filtered, no corner loss where sizes are filtered, and the keypoint segmentation,
// a classification of points from the (pseudo-)labels, off where classification is off.
// Pseudo-labels read the final score, the refinement confidence (post_processing "iou").

#include <torch/arg.h>
#include <torch/nn/pimpl.h>

#include <string>
#include <vector>

#include "stal3d/modules/detectors/anchor_trunk.h"
#include "stal3d/modules/detectors/second_iou_options.h"
#include "stal3d/modules/pfe/point_head_simple.h"
#include "stal3d/modules/pfe/voxel_set_abstraction.h"
#include "stal3d/modules/roi_heads/pvrcnn_head.h"

namespace stal3d::nn {

// One sparse stage read by the voxel set abstraction; its stride and channels come from the
// backbone (stage s has stride 2^(s-1) and the backbone's s-th channel count).
struct PVRCNNVoxelSource {
  int64_t stage = 3;
  std::vector<double> radii;
  std::vector<int64_t> nsamples;
  std::vector<std::vector<int64_t>> mlps;
};

// What PV-RCNN adds to the parts it shares with SECOND-IoU (SecondIoUOptions: voxel grid, backbones,
// anchors, proposals, RoI sampler, post-processing). Defaults: ST3D's da-waymo-kitti
// pvrcnn_old_anchor.yaml (4096 keypoints from bev, x_conv3, x_conv4 and the raw points).
struct PVRCNNPartsOptions {
  static std::vector<PVRCNNVoxelSource> da_voxel_sources();

  int64_t num_keypoints = 4096;
  int64_t num_output_features = 128;
  bool use_bev = true;  // the height-compressed map (OpenPCDet's "bev" source, stride 8)
  bool use_raw_points = true;
  std::vector<double> raw_radii{0.4, 0.8};
  std::vector<int64_t> raw_nsamples{16, 16};
  std::vector<std::vector<int64_t>> raw_mlps{{16, 16}, {16, 16}};
  std::vector<PVRCNNVoxelSource> voxel_sources = da_voxel_sources();
  std::vector<int64_t> point_cls_fc{256, 256};
  std::vector<double> gt_extra_width{0.2, 0.2, 0.2};
  // input_channels is set from num_output_features.
  PVRCNNHeadOptions roi_head;
  // The confidence label is 0 below this IoU (its upper threshold and the regression threshold are
  // the RoI sampler's cls_fg_thresh and reg_fg_thresh).
  double cls_bg_thresh = 0.25;
};

struct PVRCNNOptions {
  explicit PVRCNNOptions(SecondIoUOptions shared, PVRCNNPartsOptions parts = {})
      : shared_(std::move(shared)), parts_(std::move(parts)) {}
  TORCH_ARG(SecondIoUOptions, shared);
  TORCH_ARG(PVRCNNPartsOptions, parts);
};

// The voxel set abstraction options PVRCNN builds from `options` with a height-compressed map of
// `bev_channels` channels (exposed for tests and for tools that print the layer table).
VoxelSetAbstractionOptions vsa_options(const PVRCNNOptions& options, int64_t bev_channels);

//   PVRCNN model(PVRCNNOptions(SecondIoUOptions(3, {0.1, 0.1, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, {car})));
class PVRCNNImpl : public AnchorTrunkDetectorImpl {
 public:
  explicit PVRCNNImpl(PVRCNNOptions options) : AnchorTrunkDetectorImpl("PVRCNN"), options(std::move(options)) {
    reset();
  }
  DetectorOutput forward(const Batch& batch) override;

  PVRCNNOptions options;
  VoxelSetAbstraction pfe{nullptr};
  PointHeadSimple point_head{nullptr};
  PVRCNNHead roi_head{nullptr};

 private:
  void reset();
  // The batch's points inside the x/y range as [N, 1 + C] (batch index first), the keypoints'
  // source; a frame without any gets one point at the range's lower corner, away from every voxel,
  // so that its keypoints and RoIs pool nothing instead of failing.
  at::Tensor keypoint_source(const Batch& batch) const;
};
TORCH_MODULE(PVRCNN);

}  // namespace stal3d::nn
