#include "stal3d/modules/detectors/second_iou.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>

#include <cmath>


namespace stal3d::nn {

std::vector<int64_t> SecondIoUImpl::grid_size() const { return trunk_grid_size(options); }

void SecondIoUImpl::reset() {
  register_trunk(options);
  RoiGridPoolOptions pool;
  pool.grid_size = options.roi_grid_size();
  pool.point_cloud_range = options.point_cloud_range();
  pool.voxel_size = options.voxel_size();
  pool.downsample = grid_size()[0] / backbone_3d->output_shape()[2];
  roi_head = register_module("roi_head", SECONDHead(SECONDHeadOptions(backbone_2d->output_channels(), pool)
                                                        .shared_fc(options.roi_shared_fc())
                                                        .iou_fc(options.roi_iou_fc())
                                                        .train_proposals(options.train_proposals())
                                                        .test_proposals(options.test_proposals())
                                                        .sampler(options.roi_sampler())));
  validate(options.post_processing());
  check_precision_supported(options.precision());
}

DetectorOutput SecondIoUImpl::forward(const Batch& batch) {
  StageTimes* t = stage_times.get();
  const AnchorTrunkOutput f = run_trunk(batch, options);
  DetectorOutput out = trunk_output(f);
  if (is_training()) {
    TrunkTraining train = train_trunk(f, batch, options);
    if (t) t->mark("roi_head");
    train.anchor.iou = roi_head->sample_loss(roi_head->forward(f.bev, train.rois.rois, batch.generator), train.rois);
    out.losses = split_by_domain(train.anchor, batch.is_target);
  } else {
    if (t) t->mark("proposals_nms");
    const Proposals proposals = propose(f.boxes, f.head.cls_preds, roi_head->options.test_proposals());
    if (t) t->mark("roi_head_and_post_processing");
    out.predictions = post_process(proposals, roi_head->forward(f.bev, proposals.rois), options.post_processing());
  }
  if (t) t->finish();
  return out;
}

}  // namespace stal3d::nn
