#include "stal3d/modules/roi_heads/roi_sampler.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>

#include "stal3d/ops/iou3d.h"

namespace stal3d::nn {
namespace {

// `count` rows of `pool`, without replacement (a random permutation prefix).
at::Tensor take_without_replacement(const at::Tensor& pool, int64_t count, const c10::optional<at::Generator>& g) {
  return pool.index_select(0, at::randperm(pool.numel(), g, at::kLong).narrow(0, 0, count));
}

at::Tensor take_with_replacement(const at::Tensor& pool, int64_t count, const c10::optional<at::Generator>& g) {
  return pool.index_select(0, at::randint(pool.numel(), {count}, g, at::kLong));
}

}  // namespace

SampledRois sample_rois(const Proposals& p, const at::Tensor& gt_boxes, const at::Tensor& gt_classes,
                        const RoiSamplerOptions& o, const c10::optional<at::Generator>& generator) {
  const int64_t b = p.rois.size(0), r = o.roi_per_image;
  SampledRois out;
  out.rois = at::zeros({b, r, 7}, p.rois.options());
  out.roi_labels = at::zeros({b, r}, at::kLong);
  out.iou_targets = at::zeros({b, r}, p.rois.options());
  out.gt_of_rois = at::zeros({b, r, 7}, p.rois.options());
  out.rows = at::zeros({b, r}, at::kLong);
  out.valid = at::zeros({b, r}, at::kBool);
  const double fg_thresh = std::min(o.reg_fg_thresh, o.cls_fg_thresh);
  for (int64_t s = 0; s < b; ++s) {
    const at::Tensor valid_rows = p.valid[s].nonzero().squeeze(1);
    const at::Tensor rois = p.rois[s].index_select(0, valid_rows);
    const at::Tensor labels = p.roi_labels[s].index_select(0, valid_rows);
    at::Tensor max_iou = at::zeros({rois.size(0)}, rois.options());
    at::Tensor matched = at::zeros({rois.size(0), 7}, rois.options());
    const at::Tensor gt_rows = (gt_classes[s] != 0).nonzero().squeeze(1);
    if (gt_rows.numel() > 0 && rois.size(0) > 0) {
      const at::Tensor gts = gt_boxes[s].index_select(0, gt_rows).to(rois.scalar_type());
      const at::Tensor gt_ids = gt_classes[s].index_select(0, gt_rows).to(at::kLong);
      const at::Tensor iou = ops::boxes_iou_3d(rois.contiguous(), gts.contiguous());
      const at::Tensor same_class = labels.unsqueeze(1) == gt_ids.unsqueeze(0);
      const auto best = at::where(same_class, iou, at::zeros_like(iou)).max(1);
      max_iou = std::get<0>(best);
      matched = gts.index_select(0, std::get<1>(best));
    }
    const at::Tensor fg = (max_iou >= fg_thresh).nonzero().squeeze(1);
    const at::Tensor hard = ((max_iou < fg_thresh) & (max_iou >= o.cls_bg_thresh_lo)).nonzero().squeeze(1);
    const at::Tensor easy = (max_iou < o.cls_bg_thresh_lo).nonzero().squeeze(1);
    const int64_t fg_wanted = static_cast<int64_t>(std::llround(o.fg_ratio * r));
    std::vector<at::Tensor> picked;
    int64_t n_fg = 0;
    if (hard.numel() + easy.numel() == 0) {
      if (fg.numel() > 0) picked.push_back(take_with_replacement(fg, r, generator));  // no background at all
      n_fg = r;
    } else {
      n_fg = std::min(fg_wanted, fg.numel());
      if (n_fg > 0) picked.push_back(take_without_replacement(fg, n_fg, generator));
      const int64_t n_bg = r - n_fg;
      int64_t n_hard = hard.numel() > 0 ? std::min<int64_t>(static_cast<int64_t>(n_bg * o.hard_bg_ratio), hard.numel()) : 0;
      if (easy.numel() == 0) n_hard = n_bg;
      if (n_hard > 0) picked.push_back(take_with_replacement(hard, n_hard, generator));
      if (n_bg - n_hard > 0) picked.push_back(take_with_replacement(easy, n_bg - n_hard, generator));
    }
    if (picked.empty()) continue;  // no ROI at all: the sample contributes nothing
    const at::Tensor sel = at::cat(picked);
    const int64_t n = sel.numel();
    out.rois[s].narrow(0, 0, n).copy_(rois.index_select(0, sel));
    out.roi_labels[s].narrow(0, 0, n).copy_(labels.index_select(0, sel));
    out.iou_targets[s].narrow(0, 0, n).copy_(max_iou.index_select(0, sel));
    out.gt_of_rois[s].narrow(0, 0, n).copy_(matched.index_select(0, sel));
    out.rows[s].narrow(0, 0, n).copy_(valid_rows.index_select(0, sel));
    out.valid[s].narrow(0, 0, n).fill_(true);
  }
  return out;
}

}  // namespace stal3d::nn
