#include "stal3d/data/augment/gt_sampling.h"

#include <ATen/ATen.h>

#include <cstdlib>

#include "stal3d/ops/iou3d.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::data::augment {

void GtSampling::apply(Frame& f, std::mt19937_64& rng) const {
  std::vector<const GtDatabaseEntry*> added;
  for (const auto& [cls, group] : groups_) {
    const auto& pool = db_->entries(cls);
    int64_t want = group;
    if (limit_ && f.gt_boxes.size(0) > 0) want -= f.gt_classes.abs().eq(cls).sum().item<int64_t>();
    want = std::min<int64_t>(want, static_cast<int64_t>(pool.size()));
    if (want <= 0) continue;
    // Partial Fisher-Yates: `want` distinct entries.
    std::vector<int64_t> order(pool.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i);
    for (int64_t i = 0; i < want; ++i) {
      const int64_t j = i + static_cast<int64_t>(rng() % static_cast<uint64_t>(order.size() - i));
      std::swap(order[i], order[j]);
    }
    std::vector<at::Tensor> cand_boxes;
    for (int64_t i = 0; i < want; ++i) cand_boxes.push_back(pool[order[i]].box);
    const at::Tensor cand = at::stack(cand_boxes, 0);
    at::Tensor conflict = at::zeros({want}, at::kBool);
    if (f.gt_boxes.size(0) > 0) conflict = std::get<0>(ops::boxes_iou_bev(cand, f.gt_boxes).max(1)).gt(0);
    at::Tensor self = ops::boxes_iou_bev(cand, cand);
    self.fill_diagonal_(0);
    conflict.logical_or_(std::get<0>(self.max(1)).gt(0));
    const at::Tensor keep = conflict.logical_not().nonzero().view({-1});
    if (keep.size(0) == 0) continue;
    const at::Tensor kept = cand.index_select(0, keep);
    std::vector<at::Tensor> new_points;
    for (int64_t i = 0; i < keep.size(0); ++i) {
      const GtDatabaseEntry& e = pool[order[keep[i].item<int64_t>()]];
      at::Tensor p = e.points.clone();
      p.narrow(1, 0, 3).add_(e.box.narrow(0, 0, 3));
      new_points.push_back(p);
    }
    // The frame's own points inside the pasted boxes would overlap the objects.
    const at::Tensor inside = ops::points_in_boxes_mask(f.points.narrow(1, 0, 3).contiguous(), kept).any(0);
    select_points(f, inside.logical_not());
    new_points.insert(new_points.begin(), f.points);
    f.points = at::cat(new_points, 0);
    f.gt_boxes = at::cat({f.gt_boxes, kept}, 0);
    f.gt_classes = at::cat({f.gt_classes, at::full({kept.size(0)}, cls, at::kLong)}, 0);
    f.gt_scores = at::cat({f.gt_scores, at::ones({kept.size(0)}, at::kFloat)}, 0);
  }
}

}  // namespace stal3d::data::augment
