#pragma once
// AxisAlignedTargetAssigner (OpenPCDet dense_heads/target_assigner): per sample and per
// anchor class, nearest-BEV IoU between the class's anchors and the ground truths of that class
// (selected by |class id|, so ignored boxes with negative ids take part), force-match of every GT's
// best anchors, per-class matched / unmatched thresholds, and residual targets for positives.

#include <ATen/core/Tensor.h>

#include <vector>

#include "stal3d/modules/dense_heads/anchor_generator.h"

namespace stal3d::nn {

struct AnchorTargets {
  at::Tensor labels;       // [B, N] int64: > 0 class id, 0 background, < 0 ignored (excluded from losses)
  at::Tensor box_targets;  // [B, N, 7] residuals (zero where labels <= 0)
  at::Tensor reg_weights;  // [B, N] 1 for labels > 0
  at::Tensor matched_gt;   // [B, N] int64 index of the assigned GT, -1 when none
};

// gt_boxes [B, M, 7] with gt_classes [B, M] (signed class ids, 0 = padding row). anchors [N, 7] with
// 1-based anchor_class [N].
AnchorTargets assign_targets(const at::Tensor& anchors, const at::Tensor& anchor_class,
                             const std::vector<AnchorClassConfig>& classes, const at::Tensor& gt_boxes,
                             const at::Tensor& gt_classes);

}  // namespace stal3d::nn
