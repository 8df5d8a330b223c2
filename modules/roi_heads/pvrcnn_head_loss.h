#pragma once
// Targets and losses of PV-RCNN's RoI head (OpenPCDet's RoIHeadTemplate with pv_rcnn.yaml's
// TARGET_CONFIG and LOSS_CONFIG): the IoU-guided confidence label, the box residuals in each RoI's
// frame, and the corner regulariser.
//
// Scale filtering (STAL3D's SFM) with two stages of regression: the per-sample code weights that
// filter the anchor head's size terms filter the refinement residuals the same way, and a sample
// whose size terms are filtered gets no corner loss, because the corners depend on the box sizes
// and would supervise them again (weigh_refinement_loss). The pseudo-label thresholds read the
// final score, the refinement stage's confidence, as they read SECOND-IoU's rescored one.

#include <ATen/core/Tensor.h>

#include <vector>

#include "stal3d/modules/roi_heads/pvrcnn_head.h"
#include "stal3d/modules/roi_heads/roi_sampler.h"

namespace stal3d::nn {

struct PVRCNNLossOptions {
  double reg_fg_thresh = 0.55;  // RoIs above this IoU are regressed
  double cls_fg_thresh = 0.75;  // confidence label 1 above, 0 below cls_bg_thresh, linear between
  double cls_bg_thresh = 0.25;
  double reg_beta = 1.0 / 9.0;  // smooth-L1 of the residuals (OpenPCDet's WeightedSmoothL1Loss default)
};

// Ground truths gt_of_rois [..., 7] in the frame of their rois [..., 7] (centre at the origin,
// heading 0), with the heading turned by pi when it points backwards and clamped to [-pi/2, pi/2],
// then encoded against the RoI's size (encode_boxes). Returns [..., 7].
at::Tensor refinement_targets(const at::Tensor& rois, const at::Tensor& gt_of_rois);

// The boxes [..., 7] in world coordinates that residuals [..., 7] give for their rois.
at::Tensor decode_refinement(const at::Tensor& residuals, const at::Tensor& rois);

// The confidence label of RoIs with IoU `ious`: 1 above fg, 0 below bg, (iou - bg) / (fg - bg) between.
at::Tensor roi_iou_labels(const at::Tensor& ious, double fg, double bg);

// The head's terms before any weight, per sample, as the detector interface hands loss terms to
// the loss composer: each such that the batch's term is the sum over its samples.
struct PVRCNNLoss {
  at::Tensor cls;     // [B] BCE of the confidence, averaged over the batch's valid RoIs
  at::Tensor reg;     // [B, 7] smooth-L1 per residual component, over the RoIs above reg_fg_thresh
  at::Tensor corner;  // [B] corner loss of the refined boxes, over the same RoIs
};

PVRCNNLoss pvrcnn_head_loss(const PVRCNNHeadOutput& out, const SampledRois& sampled,
                            const PVRCNNLossOptions& options = {});

// The weighted per-sample total: cls_weight * cls + reg_weight * (reg . code_weights) +
// corner_weight * corner, where a sample whose size terms (dx, dy, dz) are filtered out (a zero
// code weight among them) gets no corner term. code_weights [B, 7]: per-sample weights of the
// residual components (all 1 without SFM). Returns [B].
at::Tensor weigh_refinement_loss(const PVRCNNLoss& loss, const at::Tensor& code_weights, double cls_weight = 1.0,
                                 double reg_weight = 1.0, double corner_weight = 1.0);

}  // namespace stal3d::nn
