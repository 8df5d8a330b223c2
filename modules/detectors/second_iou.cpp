#include "stal3d/modules/detectors/second_iou.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>

#include <cmath>

#include "stal3d/modules/backbones_2d/height_compression.h"
#include "stal3d/modules/dense_heads/target_assigner.h"
#include "stal3d/ops/voxelize.h"

namespace stal3d::nn {

std::vector<int64_t> SecondIoUImpl::grid_size() const {
  const auto g = ops::voxel_grid_size(options.voxel_size(), options.point_cloud_range());
  return {g[0], g[1], g[2]};
}

std::vector<std::string> SecondIoUImpl::class_names() const {
  std::vector<std::string> names;
  for (const AnchorClassConfig& c : options.classes()) names.push_back(c.name);
  return names;
}

void SecondIoUImpl::reset() {
  const std::vector<int64_t> g = grid_size();
  TORCH_CHECK(g[0] % 8 == 0 && g[1] % 8 == 0, "SecondIoU: the x/y grid (", g[0], " x ", g[1],
              ") must be divisible by the BEV stride 8");
  vfe = register_module("vfe", MeanVFE(MeanVFEOptions(options.point_features())));
  backbone_3d = register_module(
      "backbone_3d", VoxelBackBone8x(VoxelBackBone8xOptions(vfe->output_channels(), {g[2] + 1, g[1], g[0]})
                                         .channels(options.backbone_channels())
                                         .out_channels(options.backbone_out_channels())));
  const std::vector<int64_t> out = backbone_3d->output_shape();  // (D', H', W')
  // Channel counts flow forward from the layer above, never restated downstream.
  map_to_bev = register_module("map_to_bev",
                               HeightCompression(HeightCompressionOptions(options.backbone_out_channels(), out[0])));
  const int64_t bev_in = map_to_bev->output_channels();
  backbone_2d = register_module("backbone_2d", BaseBEVBackbone(BaseBEVBackboneOptions(bev_in)
                                                                   .layer_nums(options.bev_layer_nums())
                                                                   .layer_strides(options.bev_layer_strides())
                                                                   .num_filters(options.bev_num_filters())
                                                                   .upsample_strides(options.bev_upsample_strides())
                                                                   .num_upsample_filters(options.bev_num_upsample_filters())));
  const int64_t head_in = backbone_2d->output_channels();
  // The BEV map keeps the backbone's 8x stride only when the first level does not downsample and
  // the upsampling restores level 0's resolution (as in every SECOND config).
  dense_head = register_module("dense_head", AnchorHeadSingle(AnchorHeadSingleOptions(
                                                 head_in, options.classes(), {out[2], out[1]},
                                                 options.point_cloud_range())));
  RoiGridPoolOptions pool;
  pool.grid_size = options.roi_grid_size();
  pool.point_cloud_range = options.point_cloud_range();
  pool.voxel_size = options.voxel_size();
  pool.downsample = g[0] / out[2];
  roi_head = register_module("roi_head", SECONDHead(SECONDHeadOptions(head_in, pool)
                                                        .shared_fc(options.roi_shared_fc())
                                                        .iou_fc(options.roi_iou_fc())
                                                        .train_proposals(options.train_proposals())
                                                        .test_proposals(options.test_proposals())
                                                        .sampler(options.roi_sampler())));
  validate(options.post_processing());
  check_precision_supported(options.precision());
}

DetectorOutput SecondIoUImpl::forward(const Batch& batch) {
  TORCH_CHECK(batch.voxels.defined() && batch.coords.defined() && batch.num_points.defined(),
              "SecondIoU: the batch needs voxels, coords and num_points");
  TORCH_CHECK(batch.voxels.size(2) == options.point_features(), "SecondIoU: voxels carry ", batch.voxels.size(2),
              " point features, the model expects ", options.point_features());
  const std::vector<int64_t> g = grid_size();
  StageTimes* t = stage_times.get();
  auto mark = [t](const char* stage) {
    if (t) t->mark(stage);
  };
  mark("vfe");
  at::Tensor features = vfe->forward(batch.voxels, batch.num_points);
  mark("sparse_tensor");
  const SparseTensor voxels =
      SparseTensor::from_unsorted(features, batch.coords, {g[2] + 1, g[1], g[0]}, batch.batch_size);
  mark("backbone_3d");
  const SparseTensor encoded = backbone_3d->forward(voxels);
  mark("height_compression");
  at::Tensor dense = map_to_bev->forward(encoded);
  // The BEV backbone in the run's precision; the heads read FP32 (precision.h says why).
  at::Tensor bev;
  {
    LowerPrecisionScope lower(options.precision());
    mark("backbone_2d");
    bev = backbone_2d->forward(dense);
  }
  mark("dense_head");
  const AnchorHeadOutput head = dense_head->forward(bev);
  if (t && is_training()) {
    // Backward boundaries, from the loss down: heads, BEV backbone, sparse backbone + compression.
    t->on_gradient(bev, "heads_and_losses");
    t->on_gradient(dense, "backbone_2d");
    t->on_gradient(features, "backbone_3d_and_compression");
  }
  DetectorOutput out;
  out.spatial_features_2d = bev;
  out.cls_map = head.cls_map;
  out.cls_preds = head.cls_preds;
  out.box_preds = head.box_preds;
  out.anchors = dense_head->anchors;
  mark("decode");
  const at::Tensor boxes = dense_head->decode(head);
  if (is_training()) {
    TORCH_CHECK(batch.gt_boxes.defined() && batch.gt_classes.defined(), "SecondIoU: training needs gt_boxes and gt_classes");
    mark("assign_targets");
    const AnchorTargets targets = assign_targets(dense_head->anchors, dense_head->anchor_class, options.classes(),
                                                 batch.gt_boxes, batch.gt_classes);
    mark("anchor_losses");
    SampleLosses samples = anchor_head_sample_losses(head, targets, dense_head->anchors, options.loss());
    mark("proposals_nms");
    Proposals proposals;
    {
      torch::NoGradGuard no_grad;
      proposals = propose(boxes, head.cls_preds, roi_head->options.train_proposals());
    }
    mark("roi_sampling");
    const SampledRois sampled = sample_rois(proposals, batch.gt_boxes, batch.gt_classes, options.roi_sampler(), batch.generator);
    mark("roi_head");
    samples.iou = roi_head->sample_loss(roi_head->forward(bev, sampled.rois, batch.generator), sampled);
    out.losses = split_by_domain(samples, batch.is_target);
  } else {
    mark("proposals_nms");
    const Proposals proposals = propose(boxes, head.cls_preds, roi_head->options.test_proposals());
    mark("roi_head_and_post_processing");
    out.predictions = post_process(proposals, roi_head->forward(bev, proposals.rois), options.post_processing());
  }
  if (t) t->finish();
  return out;
}

}  // namespace stal3d::nn
