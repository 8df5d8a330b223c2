#pragma once
// SECOND-IoU: MeanVFE -> VoxelBackBone8x -> HeightCompression -> BaseBEVBackbone -> AnchorHeadSingle
// -> SECONDHead (IoU rescoring of the NMS'd proposals) -> post-processing, as an nn::Detector.

#include <torch/arg.h>
#include <torch/nn/pimpl.h>

#include <vector>

#include "stal3d/modules/backbones_2d/base_bev_backbone.h"
#include "stal3d/modules/backbones_2d/height_compression.h"
#include "stal3d/modules/backbones_3d/mean_vfe.h"
#include "stal3d/modules/backbones_3d/voxel_backbone8x.h"
#include "stal3d/modules/common/precision.h"
#include "stal3d/modules/dense_heads/anchor_head_loss.h"
#include "stal3d/modules/dense_heads/anchor_head_single.h"
#include "stal3d/modules/detectors/detector.h"
#include "stal3d/modules/roi_heads/second_head.h"

namespace stal3d::nn {

struct AnchorTrunk;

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
  TORCH_ARG(PostProcessingOptions, post_processing) = PostProcessingOptions{};
  // Arithmetic of the BEV backbone (precision.h). A run setting, not part of the model's config
  // file, so the same checkpoint evaluates in either.
  TORCH_ARG(Precision, precision) = Precision::kFloat32;
};

//   SecondIoU model(SecondIoUOptions(3, {0.1, 0.1, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, {car}));
class SecondIoUImpl : public DetectorImpl {
 public:
  explicit SecondIoUImpl(SecondIoUOptions options) : DetectorImpl("SecondIoU"), options(std::move(options)) {
    reset();
  }
  DetectorOutput forward(const Batch& batch) override;
  std::vector<std::string> class_names() const override;

  // (x, y, z) voxel grid size; sparse shape is (z + 1, y, x).
  std::vector<int64_t> grid_size() const;

  SecondIoUOptions options;
  MeanVFE vfe{nullptr};
  VoxelBackBone8x backbone_3d{nullptr};
  HeightCompression map_to_bev{nullptr};
  BaseBEVBackbone backbone_2d{nullptr};
  AnchorHeadSingle dense_head{nullptr};
  SECONDHead roi_head{nullptr};

 private:
  void reset();
  AnchorTrunk trunk() const;
};
TORCH_MODULE(SecondIoU);

}  // namespace stal3d::nn
