#include "stal3d/modules/roi_heads/pvrcnn_head_loss.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>

#include "stal3d/modules/common/box_frame.h"
#include "stal3d/modules/dense_heads/box_coder.h"
#include "stal3d/modules/losses/corner_loss.h"

namespace stal3d::nn {
namespace {

// The RoI as the anchor of its own frame: its size at the origin with heading 0.
at::Tensor frame_anchor(const at::Tensor& rois) {
  return at::cat({at::zeros_like(rois.narrow(-1, 0, 3)), rois.narrow(-1, 3, 3), at::zeros_like(rois.narrow(-1, 6, 1))},
                 -1);
}

}  // namespace

at::Tensor refinement_targets(const at::Tensor& rois, const at::Tensor& gt) {
  TORCH_CHECK(rois.sizes() == gt.sizes() && rois.size(-1) == 7, "refinement_targets: rois and gt_of_rois must be "
              "[..., 7] of the same shape, got ", rois.sizes(), " and ", gt.sizes());
  const at::Tensor heading = rois.select(-1, 6);
  at::Tensor local = at::cat({gt.narrow(-1, 0, 3) - rois.narrow(-1, 0, 3), gt.narrow(-1, 3, 3)}, -1);
  local = rotate_about_z(local, -heading);
  at::Tensor h = at::remainder(gt.select(-1, 6) - heading, 2 * M_PI);
  const at::Tensor backwards = (h > M_PI / 2) & (h < M_PI * 1.5);
  h = at::where(backwards, at::remainder(h + M_PI, 2 * M_PI), h);
  h = at::where(h > M_PI, h - 2 * M_PI, h).clamp(-M_PI / 2, M_PI / 2);
  return encode_boxes(at::cat({local, h.unsqueeze(-1)}, -1), frame_anchor(rois));
}

at::Tensor decode_refinement(const at::Tensor& residuals, const at::Tensor& rois) {
  const at::Tensor local = decode_boxes(residuals, frame_anchor(rois));
  const at::Tensor heading = rois.select(-1, 6);
  const at::Tensor turned = rotate_about_z(local.narrow(-1, 0, 6), heading);
  return at::cat({turned.narrow(-1, 0, 3) + rois.narrow(-1, 0, 3), turned.narrow(-1, 3, 3),
                  (local.select(-1, 6) + heading).unsqueeze(-1)},
                 -1);
}

at::Tensor roi_iou_labels(const at::Tensor& ious, double fg, double bg) {
  TORCH_CHECK(fg > bg, "roi_iou_labels: the foreground threshold must exceed the background one, got ", fg, " and ",
              bg);
  return ((ious - bg) / (fg - bg)).clamp(0.0, 1.0);
}

PVRCNNLoss pvrcnn_head_loss(const PVRCNNHeadOutput& out, const SampledRois& sampled, const PVRCNNLossOptions& o) {
  const int64_t b = sampled.rois.size(0), r = sampled.rois.size(1);
  TORCH_CHECK(out.cls_logits.size(0) == b && out.cls_logits.size(1) == r && out.cls_logits.size(2) == 1 &&
                  out.box_residuals.size(2) == 7,
              "pvrcnn_head_loss: expects class-agnostic outputs [", b, ", ", r, ", 1] and [", b, ", ", r,
              ", 7] for the sampled RoIs, got ", out.cls_logits.sizes(), " and ", out.box_residuals.sizes());
  const auto dtype = out.cls_logits.scalar_type();
  const at::Tensor valid = sampled.valid.to(dtype);
  PVRCNNLoss loss;
  // Confidence: BCE against the IoU-guided label, averaged over the batch's valid RoIs.
  const at::Tensor labels = roi_iou_labels(sampled.iou_targets.to(dtype), o.cls_fg_thresh, o.cls_bg_thresh);
  const at::Tensor bce = at::binary_cross_entropy_with_logits(out.cls_logits.squeeze(2), labels, {}, {},
                                                              at::Reduction::None);
  loss.cls = (bce * valid).sum(1) / valid.sum().clamp_min(1.0);
  // Residuals of the RoIs above reg_fg_thresh, summed and normalised by their count.
  const at::Tensor fg = (sampled.valid & (sampled.iou_targets > o.reg_fg_thresh)).to(dtype);
  const at::Tensor fg_count = fg.sum().clamp_min(1.0);
  const at::Tensor targets = refinement_targets(sampled.rois, sampled.gt_of_rois.to(sampled.rois.scalar_type()));
  const at::Tensor diff = (out.box_residuals - targets.to(dtype)).abs();
  const at::Tensor smooth = at::where(diff < o.reg_beta, 0.5 * diff * diff / o.reg_beta, diff - 0.5 * o.reg_beta);
  loss.reg = (smooth * fg.unsqueeze(2)).sum(1) / fg_count;
  // Corners of the refined boxes against the ground truth.
  const at::Tensor refined = decode_refinement(out.box_residuals, sampled.rois.to(dtype));
  const at::Tensor corners =
      corner_loss(refined.reshape({b * r, 7}), sampled.gt_of_rois.to(dtype).reshape({b * r, 7})).view({b, r});
  loss.corner = (corners * fg).sum(1) / fg_count;
  return loss;
}

at::Tensor weigh_refinement_loss(const PVRCNNLoss& loss, const at::Tensor& code_weights, double cls_weight,
                                 double reg_weight, double corner_weight) {
  const int64_t b = loss.cls.size(0);
  TORCH_CHECK(code_weights.dim() == 2 && code_weights.size(0) == b && code_weights.size(1) == 7,
              "weigh_refinement_loss: code_weights must be [", b, ", 7], got ", code_weights.sizes());
  const at::Tensor w = code_weights.to(loss.reg.scalar_type());
  const at::Tensor sizes_kept = (w.narrow(1, 3, 3) > 0).all(1).to(w.scalar_type());
  return cls_weight * loss.cls + reg_weight * (loss.reg * w).sum(1) + corner_weight * loss.corner * sizes_kept;
}

}  // namespace stal3d::nn
