#pragma once
// SECOND-IoU: MeanVFE -> VoxelBackBone8x -> HeightCompression -> BaseBEVBackbone -> AnchorHeadSingle
// -> SECONDHead (IoU rescoring of the NMS'd proposals) -> post-processing. forward(Batch) returns
// the loss terms in training and per-frame predictions in eval, plus what STAL3D reads from inside
// the network: the BEV map and the per-location anchor class logits.

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

#include <array>
#include <vector>

#include "stal3d/modules/backbones_2d/base_bev_backbone.h"
#include "stal3d/modules/backbones_2d/height_compression.h"
#include "stal3d/modules/backbones_3d/mean_vfe.h"
#include "stal3d/modules/backbones_3d/voxel_backbone8x.h"
#include "stal3d/modules/common/precision.h"
#include "stal3d/modules/dense_heads/anchor_head_loss.h"
#include "stal3d/modules/dense_heads/anchor_head_single.h"
#include "stal3d/modules/detectors/batch.h"
#include "stal3d/modules/detectors/post_processing.h"
#include "stal3d/modules/detectors/stage_times.h"
#include "stal3d/modules/roi_heads/second_head.h"

namespace stal3d::nn {

using CodeWeights = std::array<double, 7>;

struct SecondIoUOptions {
  SecondIoUOptions(int64_t point_features, std::vector<double> voxel_size, std::vector<double> point_cloud_range,
                   std::vector<AnchorClassConfig> classes)
      : point_features_(point_features),
        voxel_size_(std::move(voxel_size)),
        point_cloud_range_(std::move(point_cloud_range)),
        classes_(std::move(classes)) {}
  TORCH_ARG(int64_t, point_features);  // VFE input channels (x, y, z only in the DA configs)
  TORCH_ARG(std::vector<double>, voxel_size);
  TORCH_ARG(std::vector<double>, point_cloud_range);
  TORCH_ARG(std::vector<AnchorClassConfig>, classes);
  TORCH_ARG(std::vector<int64_t>, backbone_channels) = std::vector<int64_t>{16, 32, 64, 64};
  TORCH_ARG(int64_t, backbone_out_channels) = 128;
  TORCH_ARG(std::vector<int64_t>, bev_layer_nums) = std::vector<int64_t>{5, 5};
  TORCH_ARG(std::vector<int64_t>, bev_layer_strides) = std::vector<int64_t>{1, 2};
  TORCH_ARG(std::vector<int64_t>, bev_num_filters) = std::vector<int64_t>{128, 256};
  TORCH_ARG(std::vector<double>, bev_upsample_strides) = std::vector<double>{1, 2};
  TORCH_ARG(std::vector<int64_t>, bev_num_upsample_filters) = std::vector<int64_t>{256, 256};
  TORCH_ARG(std::vector<int64_t>, roi_shared_fc) = std::vector<int64_t>{256, 256};
  TORCH_ARG(std::vector<int64_t>, roi_iou_fc) = std::vector<int64_t>{256, 256};
  TORCH_ARG(int64_t, roi_grid_size) = 7;
  TORCH_ARG(ProposalOptions, train_proposals) = nn::train_proposals();
  TORCH_ARG(ProposalOptions, test_proposals) = nn::test_proposals();
  TORCH_ARG(RoiSamplerOptions, roi_sampler) = RoiSamplerOptions{};
  TORCH_ARG(AnchorHeadLossOptions, loss) = AnchorHeadLossOptions{};
  TORCH_ARG(double, iou_loss_weight) = 1.0;
  TORCH_ARG(PostProcessingOptions, post_processing) = PostProcessingOptions{};
  // Per-domain switches (STAL3D's Scale Filtering Module): regression components and whether the
  // classification term applies, for source and for target samples.
  TORCH_ARG(CodeWeights, source_code_weights) = CodeWeights{1, 1, 1, 1, 1, 1, 1};
  TORCH_ARG(CodeWeights, target_code_weights) = CodeWeights{1, 1, 1, 1, 1, 1, 1};
  TORCH_ARG(bool, source_cls_loss) = true;
  TORCH_ARG(bool, target_cls_loss) = true;
  // Arithmetic of the BEV backbone (precision.h). A run setting, not part of the model's config
  // file, so the same checkpoint evaluates in either.
  TORCH_ARG(Precision, precision) = Precision::kFloat32;
};

struct DetectorLosses {
  at::Tensor cls, loc, dir, iou;
  at::Tensor total() const { return cls + loc + dir + iou; }
};

struct DetectorOutput {
  DetectorLosses losses;                       // training mode
  std::vector<FramePredictions> predictions;   // eval mode
  at::Tensor spatial_features_2d;              // [B, C, H, W] BEV features
  at::Tensor cls_map;                          // [B, A * num_class, H, W] raw anchor class logits
  at::Tensor cls_preds;                        // [B, H * W * A, num_class] the same logits, per anchor
  at::Tensor box_preds;                        // [B, H * W * A, 7] box residuals (RG_AL reads them)
  at::Tensor anchors;                          // [H * W * A, 7] the anchors box_preds are residuals of
};

//   SecondIoU model(SecondIoUOptions(3, {0.1, 0.1, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, {car}));
class SecondIoUImpl : public torch::nn::Cloneable<SecondIoUImpl> {
 public:
  explicit SecondIoUImpl(SecondIoUOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  DetectorOutput forward(const Batch& batch);

  // (x, y, z) voxel grid size; sparse shape is (z + 1, y, x).
  std::vector<int64_t> grid_size() const;

  SecondIoUOptions options;
  MeanVFE vfe{nullptr};
  VoxelBackBone8x backbone_3d{nullptr};
  HeightCompression map_to_bev{nullptr};
  BaseBEVBackbone backbone_2d{nullptr};
  AnchorHeadSingle dense_head{nullptr};
  SECONDHead roi_head{nullptr};

  // Set to record per-stage forward / backward times (benchmarks, STAL3D_TIMING); null = off.
  std::shared_ptr<StageTimes> stage_times;
};
TORCH_MODULE(SecondIoU);

}  // namespace stal3d::nn
