#pragma once
// The options of SECOND-IoU, which are also the parts every anchor-based detector here shares
// (voxel grid, VFE, sparse and BEV backbones, anchor head, proposals, RoI sampler, post-processing,
// precision): PV-RCNN takes them with what it adds (pv_rcnn.h).

#include <torch/arg.h>

#include <vector>

#include "stal3d/modules/common/precision.h"
#include "stal3d/modules/dense_heads/anchor_generator.h"
#include "stal3d/modules/dense_heads/anchor_head_loss.h"
#include "stal3d/modules/detectors/post_processing.h"
#include "stal3d/modules/roi_heads/proposal_layer.h"
#include "stal3d/modules/roi_heads/roi_sampler.h"

namespace stal3d::nn {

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

}  // namespace stal3d::nn
