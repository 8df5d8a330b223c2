#include "stal3d/modules/detectors/anchor_trunk.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>

#include "stal3d/modules/dense_heads/target_assigner.h"
#include "stal3d/ops/voxelize.h"

namespace stal3d::nn {
namespace {

void mark(StageTimes* t, const char* stage) {
  if (t) t->mark(stage);
}

}  // namespace

std::vector<int64_t> trunk_grid_size(const SecondIoUOptions& options) {
  const auto g = ops::voxel_grid_size(options.voxel_size(), options.point_cloud_range());
  return {g[0], g[1], g[2]};
}

void AnchorTrunkDetectorImpl::register_trunk(const SecondIoUOptions& options) {
  const std::vector<int64_t> g = trunk_grid_size(options);
  TORCH_CHECK(g[0] % 8 == 0 && g[1] % 8 == 0, name(), ": the x/y grid (", g[0], " x ", g[1],
              ") must be divisible by the BEV stride 8");
  vfe = register_module("vfe", MeanVFE(MeanVFEOptions(options.point_features())));
  backbone_3d = register_module(
      "backbone_3d", VoxelBackBone8x(VoxelBackBone8xOptions(vfe->output_channels(), {g[2] + 1, g[1], g[0]})
                                         .channels(options.backbone_channels())
                                         .out_channels(options.backbone_out_channels())));
  const std::vector<int64_t> out = backbone_3d->output_shape();  // (D', H', W')
  // Channel counts flow forward from the layer above, never restated downstream.
  map_to_bev = register_module(
      "map_to_bev", HeightCompression(HeightCompressionOptions(options.backbone_out_channels(), out[0])));
  backbone_2d = register_module(
      "backbone_2d", BaseBEVBackbone(BaseBEVBackboneOptions(map_to_bev->output_channels())
                                         .layer_nums(options.bev_layer_nums())
                                         .layer_strides(options.bev_layer_strides())
                                         .num_filters(options.bev_num_filters())
                                         .upsample_strides(options.bev_upsample_strides())
                                         .num_upsample_filters(options.bev_num_upsample_filters())));
  // The BEV map keeps the backbone's 8x stride only when the first level does not downsample and
  // the upsampling restores level 0's resolution (as in every SECOND config).
  dense_head = register_module(
      "dense_head", AnchorHeadSingle(AnchorHeadSingleOptions(backbone_2d->output_channels(), options.classes(),
                                                             {out[2], out[1]}, options.point_cloud_range())));
}

std::vector<std::string> AnchorTrunkDetectorImpl::class_names() const {
  std::vector<std::string> names;
  for (const AnchorClassConfig& c : dense_head->options.classes()) names.push_back(c.name);
  return names;
}

AnchorTrunkOutput AnchorTrunkDetectorImpl::run_trunk(const Batch& batch, const SecondIoUOptions& options) {
  StageTimes* t = stage_times.get();
  const bool training = is_training();
  TORCH_CHECK(batch.voxels.defined() && batch.coords.defined() && batch.num_points.defined(),
              "the batch needs voxels, coords and num_points");
  TORCH_CHECK(batch.voxels.size(2) == options.point_features(), "voxels carry ", batch.voxels.size(2),
              " point features, the model expects ", options.point_features());
  const std::vector<int64_t> g = trunk_grid_size(options);
  AnchorTrunkOutput f;
  mark(t, "vfe");
  f.voxel_features = vfe->forward(batch.voxels, batch.num_points);
  mark(t, "sparse_tensor");
  const SparseTensor voxels =
      SparseTensor::from_unsorted(f.voxel_features, batch.coords, {g[2] + 1, g[1], g[0]}, batch.batch_size);
  // Both backbones in the run's precision; the heads read FP32 (precision.h says why).
  {
    LowerPrecisionScope lower(options.precision());
    mark(t, "backbone_3d");
    f.encoded = backbone_3d->forward_multi_scale(voxels);
  }
  mark(t, "height_compression");
  f.dense = map_to_bev->forward(f.encoded.out);
  {
    LowerPrecisionScope lower(options.precision());
    mark(t, "backbone_2d");
    f.bev = backbone_2d->forward(f.dense);
  }
  mark(t, "dense_head");
  f.head = dense_head->forward(f.bev);
  if (t && training) {
    // Backward boundaries, from the loss down: heads, BEV backbone, sparse backbone + compression.
    t->on_gradient(f.bev, "heads_and_losses");
    t->on_gradient(f.dense, "backbone_2d");
    t->on_gradient(f.voxel_features, "backbone_3d_and_compression");
  }
  mark(t, "decode");
  f.boxes = dense_head->decode(f.head);
  return f;
}

DetectorOutput AnchorTrunkDetectorImpl::trunk_output(const AnchorTrunkOutput& f) const {
  DetectorOutput out;
  out.spatial_features_2d = f.bev;
  out.cls_map = f.head.cls_map;
  out.cls_preds = f.head.cls_preds;
  out.box_preds = f.head.box_preds;
  out.anchors = dense_head->anchors;
  return out;
}

TrunkTraining AnchorTrunkDetectorImpl::train_trunk(const AnchorTrunkOutput& f, const Batch& batch,
                                                   const SecondIoUOptions& options) {
  StageTimes* t = stage_times.get();
  TORCH_CHECK(batch.gt_boxes.defined() && batch.gt_classes.defined(), "training needs gt_boxes and gt_classes");
  mark(t, "assign_targets");
  const AnchorTargets targets = assign_targets(dense_head->anchors, dense_head->anchor_class,
                                               options.classes(), batch.gt_boxes, batch.gt_classes);
  mark(t, "anchor_losses");
  TrunkTraining out;
  out.anchor = anchor_head_sample_losses(f.head, targets, dense_head->anchors, options.loss());
  mark(t, "proposals_nms");
  Proposals proposals;
  {
    torch::NoGradGuard no_grad;
    proposals = propose(f.boxes, f.head.cls_preds, options.train_proposals());
  }
  mark(t, "roi_sampling");
  out.rois = sample_rois(proposals, batch.gt_boxes, batch.gt_classes, options.roi_sampler(), batch.generator);
  return out;
}

}  // namespace stal3d::nn
