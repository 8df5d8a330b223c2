#include "stal3d/modules/dense_heads/target_assigner.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include "stal3d/modules/dense_heads/box_coder.h"
#include "stal3d/ops/iou3d.h"

#include <vector>

namespace stal3d::nn {

AnchorTargets assign_targets(const at::Tensor& anchors, const at::Tensor& anchor_class,
                             const std::vector<AnchorClassConfig>& classes, const at::Tensor& gt_boxes,
                             const at::Tensor& gt_classes) {
  TORCH_CHECK(gt_boxes.dim() == 3 && gt_boxes.size(2) == 7, "assign_targets: gt_boxes must be [B, M, 7], got ",
              gt_boxes.sizes());
  TORCH_CHECK(gt_classes.dim() == 2 && gt_classes.size(0) == gt_boxes.size(0) && gt_classes.size(1) == gt_boxes.size(1),
              "assign_targets: gt_classes must be [B, M] matching gt_boxes");
  const int64_t b = gt_boxes.size(0), n = anchors.size(0);
  AnchorTargets t;
  t.labels = at::zeros({b, n}, at::kLong);
  t.box_targets = at::zeros({b, n, 7}, anchors.options());
  t.reg_weights = at::zeros({b, n}, anchors.options());
  t.matched_gt = at::full({b, n}, -1, at::kLong);
  const at::Tensor gt_cls_long = gt_classes.to(at::kLong);
  // The anchors of each class are the same for every sample: select them once.
  std::vector<at::Tensor> rows_of_class, anchors_of_class;
  for (size_t c = 0; c < classes.size(); ++c) {
    rows_of_class.push_back((anchor_class == static_cast<int64_t>(c) + 1).nonzero().squeeze(1));
    anchors_of_class.push_back(anchors.index_select(0, rows_of_class.back()));
  }
  for (int64_t s = 0; s < b; ++s) {
    for (size_t c = 0; c < classes.size(); ++c) {
      const int64_t class_id = static_cast<int64_t>(c) + 1;
      const at::Tensor& anchor_rows = rows_of_class[c];
      const at::Tensor gt_rows = (gt_cls_long[s].abs() == class_id).nonzero().squeeze(1);
      const int64_t na = anchor_rows.numel(), ng = gt_rows.numel();
      if (na == 0) continue;
      at::Tensor labels = at::full({na}, -1, at::kLong);
      at::Tensor gt_of_anchor = at::full({na}, -1, at::kLong);
      const at::Tensor& class_anchors = anchors_of_class[c];
      at::Tensor bg;
      at::Tensor force_rows, force_gt;
      const at::Tensor gts = gt_boxes[s].index_select(0, gt_rows).to(anchors.scalar_type());
      const at::Tensor gt_ids = gt_cls_long[s].index_select(0, gt_rows);
      if (ng > 0) {
        const at::Tensor iou = ops::boxes_iou_bev_nearest(class_anchors, gts);  // [na, ng]
        auto [anchor_max, anchor_arg] = iou.max(1);
        at::Tensor gt_max = std::get<0>(iou.max(0));
        // A GT without any overlapping anchor forces nothing (OpenPCDet sets its max to -1).
        gt_max = at::where(gt_max == 0, at::full_like(gt_max, -1), gt_max);
        force_rows = (iou == gt_max.unsqueeze(0)).nonzero().select(1, 0);
        force_gt = anchor_arg.index_select(0, force_rows);
        labels.index_put_({force_rows}, gt_ids.index_select(0, force_gt));
        gt_of_anchor.index_put_({force_rows}, force_gt);
        const at::Tensor pos = anchor_max >= classes[c].matched_threshold;
        labels = at::where(pos, gt_ids.index_select(0, anchor_arg), labels);
        gt_of_anchor = at::where(pos, anchor_arg, gt_of_anchor);
        bg = anchor_max < classes[c].unmatched_threshold;
      } else {
        bg = at::ones({na}, at::kBool);
      }
      const at::Tensor fg = labels > 0;
      labels = at::where(bg, at::zeros_like(labels), labels);
      if (ng > 0 && force_rows.numel() > 0) {
        // Force-matched anchors win over the background rule.
        labels.index_put_({force_rows}, gt_ids.index_select(0, force_gt));
      }
      at::Tensor targets = at::zeros({na, 7}, anchors.options());
      at::Tensor weights = at::zeros({na}, anchors.options());
      const at::Tensor fg_rows = fg.nonzero().squeeze(1);
      if (fg_rows.numel() > 0) {
        const at::Tensor matched = gts.index_select(0, gt_of_anchor.index_select(0, fg_rows));
        targets.index_put_({fg_rows}, encode_boxes(matched, class_anchors.index_select(0, fg_rows)));
        weights.index_put_({fg_rows}, at::ones({fg_rows.numel()}, anchors.options()));
      }
      // Back to the sample's GT row numbering.
      const at::Tensor assigned_gt =
          ng > 0 ? at::where(gt_of_anchor >= 0, gt_rows.index_select(0, gt_of_anchor.clamp_min(0)), gt_of_anchor)
                 : gt_of_anchor;
      t.labels[s].index_put_({anchor_rows}, labels);
      t.box_targets[s].index_put_({anchor_rows}, targets);
      t.reg_weights[s].index_put_({anchor_rows}, weights);
      t.matched_gt[s].index_put_({anchor_rows}, assigned_gt);
    }
  }
  return t;
}

}  // namespace stal3d::nn
