#include "stal3d/modules/detectors/pv_rcnn.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include "stal3d/modules/roi_heads/pvrcnn_head_loss.h"

namespace stal3d::nn {

std::vector<PVRCNNVoxelSource> PVRCNNPartsOptions::da_voxel_sources() {
  return {{3, {1.2, 2.4}, {16, 32}, {{64, 64}, {64, 64}}}, {4, {2.4, 4.8}, {16, 32}, {{64, 64}, {64, 64}}}};
}

VoxelSetAbstractionOptions vsa_options(const PVRCNNOptions& options, int64_t bev_channels) {
  const SecondIoUOptions& s = options.shared();
  const PVRCNNPartsOptions& p = options.parts();
  TORCH_CHECK(s.point_features() >= 3, "PVRCNN: points need x, y, z (point_features ", s.point_features(), ")");
  VoxelSetAbstractionOptions v(s.voxel_size(), s.point_cloud_range());
  v.num_keypoints(p.num_keypoints).num_output_features(p.num_output_features);
  // OpenPCDet's "bev" source is the height-compressed map at the backbone's stride 8.
  v.bev_channels(p.use_bev ? bev_channels : 0).bev_stride(8);
  v.use_raw_points(p.use_raw_points);
  v.raw_points(StackSAModuleOptions()
                   .in_channels(s.point_features() - 3)
                   .radii(p.raw_radii)
                   .nsamples(p.raw_nsamples)
                   .mlps(p.raw_mlps));
  std::vector<VsaVoxelSource> sources;
  for (const PVRCNNVoxelSource& src : p.voxel_sources) {
    TORCH_CHECK(src.stage >= 1 && src.stage <= 4, "PVRCNN: voxel source stage must be 1..4 (x_conv1..x_conv4), got ",
                src.stage);
    TORCH_CHECK(static_cast<int64_t>(s.backbone_channels().size()) >= src.stage,
                "PVRCNN: the backbone has no stage ", src.stage);
    VsaVoxelSource v_src;
    v_src.stage = src.stage;
    v_src.downsample = int64_t{1} << (src.stage - 1);
    v_src.sa = StackSAModuleOptions()
                   .in_channels(s.backbone_channels()[src.stage - 1])
                   .radii(src.radii)
                   .nsamples(src.nsamples)
                   .mlps(src.mlps);
    sources.push_back(v_src);
  }
  v.voxel_sources(sources);
  validate(v);
  return v;
}

void PVRCNNImpl::reset() {
  const SecondIoUOptions& s = options.shared();
  const PVRCNNPartsOptions& p = options.parts();
  register_trunk(s);
  pfe = register_module("pfe", VoxelSetAbstraction(vsa_options(options, map_to_bev->output_channels())));
  PointHeadSimpleOptions point(pfe->fused_input_channels());
  point.cls_fc(p.point_cls_fc).gt_extra_width(p.gt_extra_width);
  point_head = register_module("point_head", PointHeadSimple(point));
  PVRCNNHeadOptions head = p.roi_head;
  head.input_channels(p.num_output_features);
  roi_head = register_module("roi_head", PVRCNNHead(head));
  TORCH_CHECK(p.cls_bg_thresh <= s.roi_sampler().cls_fg_thresh, "PVRCNN: cls_bg_thresh (", p.cls_bg_thresh,
              ") must not exceed the sampler's cls_fg_thresh (", s.roi_sampler().cls_fg_thresh, ")");
  validate(s.post_processing());
  check_precision_supported(s.precision());
}

at::Tensor PVRCNNImpl::keypoint_source(const Batch& batch) const {
  TORCH_CHECK(static_cast<int64_t>(batch.points.size()) == batch.batch_size, "PVRCNN: the batch carries ",
              batch.points.size(), " point sets for ", batch.batch_size, " frames (Batch::points, one per frame)");
  const std::vector<double>& r = options.shared().point_cloud_range();
  std::vector<at::Tensor> frames;
  for (int64_t b = 0; b < batch.batch_size; ++b) {
    const at::Tensor& pts = batch.points[b];
    TORCH_CHECK(pts.dim() == 2 && pts.size(1) == options.shared().point_features(), "PVRCNN: frame ", b,
                "'s points must be [N, ", options.shared().point_features(), "], got ", pts.sizes());
    // OpenPCDet's mask_points_by_range: x and y only.
    const at::Tensor x = pts.select(1, 0), y = pts.select(1, 1);
    at::Tensor kept = pts.index({(x >= r[0]) & (x <= r[3]) & (y >= r[1]) & (y <= r[4])});
    if (kept.size(0) == 0) {
      kept = at::zeros({1, pts.size(1)}, pts.options());
      kept.narrow(1, 0, 3).copy_(at::tensor(std::vector<double>{r[0], r[1], r[2]}).to(pts.scalar_type()));
    }
    frames.push_back(at::cat({at::full({kept.size(0), 1}, static_cast<double>(b), kept.options()), kept}, 1));
  }
  return at::cat(frames);
}

DetectorOutput PVRCNNImpl::forward(const Batch& batch) {
  StageTimes* t = stage_times.get();
  const SecondIoUOptions& s = options.shared();
  const AnchorTrunkOutput f = run_trunk(batch, s);
  DetectorOutput out = trunk_output(f);
  if (t) t->mark("voxel_set_abstraction");
  const VsaOutput k = pfe->forward({keypoint_source(batch), batch.batch_size, &f.encoded, f.dense});
  if (t) t->mark("point_head");
  const at::Tensor point_logits = point_head->forward(k.point_features_before_fusion);
  const at::Tensor point_scores = PointHeadSimpleImpl::point_scores(point_logits);
  if (is_training()) {
    TrunkTraining train = train_trunk(f, batch, s);
    if (t) t->mark("point_loss");
    const at::Tensor labels = point_head->assign_targets(k.point_coords, batch.gt_boxes, batch.gt_classes);
    train.anchor.point_cls = point_head->sample_loss(point_logits, labels, k.point_coords, batch.batch_size);
    if (t) t->mark("roi_head");
    const PVRCNNHeadOutput head =
        roi_head->forward(train.rois.rois, k.point_coords, k.point_features, point_scores, batch.generator);
    PVRCNNLossOptions lo;
    lo.reg_fg_thresh = s.roi_sampler().reg_fg_thresh;
    lo.cls_fg_thresh = s.roi_sampler().cls_fg_thresh;
    lo.cls_bg_thresh = options.parts().cls_bg_thresh;
    const PVRCNNLoss loss = pvrcnn_head_loss(head, train.rois, lo);
    train.anchor.iou = loss.cls;
    train.anchor.refine_loc = loss.reg;
    train.anchor.refine_corner = loss.corner;
    out.losses = split_by_domain(train.anchor, batch.is_target);
  } else {
    if (t) t->mark("proposals_nms");
    Proposals proposals = propose(f.boxes, f.head.cls_preds, s.test_proposals());
    if (t) t->mark("roi_head");
    const PVRCNNHeadOutput head = roi_head->forward(proposals.rois, k.point_coords, k.point_features, point_scores);
    if (t) t->mark("post_processing");
    // The refined boxes, scored by the refinement confidence, go through SECOND-IoU's post-processing.
    proposals.rois = decode_refinement(head.box_residuals, proposals.rois);
    out.predictions = post_process(proposals, head.cls_logits.squeeze(2), s.post_processing());
  }
  if (t) t->finish();
  return out;
}

}  // namespace stal3d::nn
