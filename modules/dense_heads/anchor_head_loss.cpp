#include "stal3d/modules/dense_heads/anchor_head_loss.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include "stal3d/modules/dense_heads/box_coder.h"
#include "stal3d/modules/losses/losses.h"

namespace stal3d::nn {

SampleLosses anchor_head_sample_losses(const AnchorHeadOutput& out, const AnchorTargets& targets,
                                       const at::Tensor& anchors, const AnchorHeadLossOptions& o) {
  const at::Tensor& labels = targets.labels;
  const int64_t b = labels.size(0);
  const int64_t num_class = out.cls_preds.size(2);
  TORCH_CHECK(out.cls_preds.size(0) == b && out.cls_preds.size(1) == labels.size(1),
              "anchor_head_loss: predictions for ", out.cls_preds.size(1), " anchors but targets for ", labels.size(1));
  const auto opts = out.cls_preds.options();
  const at::Tensor positives = (labels > 0).to(opts.dtype());
  const at::Tensor negatives = (labels == 0).to(opts.dtype());
  // Dividing by the batch size up front makes the batch's term a plain sum over samples.
  const at::Tensor normaliser = positives.sum(1, true).clamp_min(1.0) * static_cast<double>(b);

  SampleLosses l;
  // Classification: one-hot over the classes (background column dropped), ignored anchors weight 0.
  const at::Tensor cls_weights = (negatives + positives) / normaliser;
  const at::Tensor one_hot =
      at::one_hot(labels.clamp_min(0), num_class + 1).narrow(-1, 1, num_class).to(opts.dtype());
  l.cls = sigmoid_focal_loss(out.cls_preds, one_hot, cls_weights, o.focal_alpha, o.focal_gamma).sum({1, 2});

  // Regression on positives, sin-difference on the heading, one column per code component.
  const at::Tensor reg_weights = positives / normaliser;
  auto [preds, tgts] = add_sin_difference(out.box_preds, targets.box_targets.to(opts.dtype()));
  const at::Tensor ones = at::ones({preds.size(-1)}, opts);
  l.loc = weighted_smooth_l1(preds, tgts, reg_weights, ones, o.smooth_l1_beta).sum(1);

  // Direction bins of the GT heading (anchor heading + residual) on positives.
  const at::Tensor gt_heading = targets.box_targets.select(-1, 6) + anchors.select(-1, 6).unsqueeze(0);
  const at::Tensor dir_targets = direction_bins(gt_heading, o.dir_offset, o.num_dir_bins);
  l.dir = weighted_cross_entropy(out.dir_preds, dir_targets, reg_weights).sum(1);
  l.iou = at::zeros({b}, opts);
  return l;
}

}  // namespace stal3d::nn
