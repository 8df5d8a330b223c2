#include "stal3d/trainers/pseudo_label/quality.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <numeric>

#include "stal3d/ops/iou3d.h"

namespace stal3d::trainers {
namespace {

// Greedy matching of `dets` (indices into the rows of iou, in descending score order) to the
// columns not yet taken; returns how many matched and marks the taken columns.
int64_t greedy_match(const at::Tensor& iou, const std::vector<int64_t>& dets, double thresh,
                     std::vector<char>& taken) {
  if (dets.empty() || taken.empty()) return 0;
  const at::Tensor c = iou.to(at::kDouble).contiguous();
  const double* d = c.data_ptr<double>();
  const int64_t g = c.size(1);
  int64_t matched = 0;
  for (int64_t i : dets) {
    int64_t best = -1;
    double best_iou = thresh;
    for (int64_t j = 0; j < g; ++j)
      if (!taken[static_cast<size_t>(j)] && d[i * g + j] >= best_iou) {
        if (best >= 0 && d[i * g + j] == best_iou) continue;  // first of equal IoUs
        best = j;
        best_iou = d[i * g + j];
      }
    if (best >= 0) {
      taken[static_cast<size_t>(best)] = 1;
      ++matched;
    }
  }
  return matched;
}

void finish(ClassQuality& q) {
  q.fn = q.num_gt - q.tp;
  q.fp = q.num_positive - q.tp;
  q.precision = q.num_positive > 0 ? static_cast<double>(q.tp) / q.num_positive : 0.0;
  q.recall = q.num_gt > 0 ? static_cast<double>(q.tp) / q.num_gt : 0.0;
}

}  // namespace

PseudoLabelQuality pseudo_label_quality(const PseudoLabelMap& labels, const GtBoxMap& gt,
                                        const QualityOptions& o) {
  TORCH_CHECK(o.num_classes >= 1, "pseudo_label_quality: num_classes must be >= 1, got ", o.num_classes);
  TORCH_CHECK(o.iou_thresholds.size() == 1 || static_cast<int64_t>(o.iou_thresholds.size()) == o.num_classes,
              "pseudo_label_quality: expected 1 or ", o.num_classes, " IoU thresholds, got ", o.iou_thresholds.size());
  for (const auto& [id, p] : labels)
    TORCH_CHECK(gt.count(id), "pseudo_label_quality: frame ", id, " has pseudo-labels but no ground truth");
  PseudoLabelQuality out;
  for (int64_t c = 1; c <= o.num_classes; ++c) {
    ClassQuality q;
    q.cls = c;
    q.iou_thresh = o.iou_thresholds.size() == 1 ? o.iou_thresholds[0] : o.iou_thresholds[static_cast<size_t>(c - 1)];
    out.classes.push_back(q);
  }
  for (const auto& [id, g] : gt) {
    const int64_t num_g = g.boxes.defined() ? g.boxes.size(0) : 0;
    TORCH_CHECK(num_g == 0 || (g.boxes.dim() == 2 && g.boxes.size(1) == 7 && g.classes.defined() &&
                               g.classes.dim() == 1 && g.classes.size(0) == num_g),
                "pseudo_label_quality: frame ", id, ": expected ground-truth boxes [G, 7] and classes [G]");
    const at::Tensor g_boxes = num_g ? g.boxes.to(at::kFloat).contiguous() : at::zeros({0, 7}, at::kFloat);
    const at::Tensor g_cls = num_g ? g.classes.to(at::kLong).contiguous() : at::zeros({0}, at::kLong);
    const auto it = labels.find(id);
    const PseudoBoxes p = it == labels.end() || it->second.empty() ? PseudoBoxes::make_empty() : it->second;
    p.check("pseudo_label_quality: frame " + id);
    for (int64_t i = 0; i < num_g; ++i) {
      const int64_t c = g_cls.data_ptr<int64_t>()[i];
      TORCH_CHECK(c >= 1 && c <= o.num_classes, "pseudo_label_quality: frame ", id, ": ground-truth class ", c,
                  " outside 1..", o.num_classes);
    }
    const at::Tensor p_cls = p.classes.contiguous();
    const at::Tensor p_score = p.scores.contiguous();
    for (int64_t i = 0; i < p.size(); ++i) {
      const int64_t c = std::abs(p_cls.data_ptr<int64_t>()[i]);
      TORCH_CHECK(c >= 1 && c <= o.num_classes, "pseudo_label_quality: frame ", id, ": pseudo-label class ",
                  p_cls.data_ptr<int64_t>()[i], " outside +-1..", o.num_classes);
    }
    for (ClassQuality& q : out.classes) {
      const at::Tensor gi = g_cls.eq(q.cls).nonzero().view({-1});
      const at::Tensor gb = g_boxes.index_select(0, gi);
      std::vector<int64_t> pos, ign;
      for (int64_t i = 0; i < p.size(); ++i) {
        const int64_t c = p_cls.data_ptr<int64_t>()[i];
        if (c == q.cls) pos.push_back(i);
        if (c == -q.cls) ign.push_back(i);
      }
      const float* s = p_score.data_ptr<float>();
      // Descending score; ties keep the stored order.
      auto by_score = [s](int64_t a, int64_t b) { return s[a] > s[b]; };
      std::stable_sort(pos.begin(), pos.end(), by_score);
      std::stable_sort(ign.begin(), ign.end(), by_score);
      q.num_gt += gb.size(0);
      q.num_positive += static_cast<int64_t>(pos.size());
      q.num_ignored += static_cast<int64_t>(ign.size());
      if (gb.size(0) == 0 || p.empty()) continue;
      const at::Tensor iou = ops::boxes_iou_3d(p.boxes.contiguous(), gb.contiguous());
      std::vector<char> taken(static_cast<size_t>(gb.size(0)), 0);
      q.tp += greedy_match(iou, pos, q.iou_thresh, taken);
      q.ignored_on_missed_gt += greedy_match(iou, ign, q.iou_thresh, taken);
    }
  }
  out.total.iou_thresh = 0;
  for (ClassQuality& q : out.classes) {
    finish(q);
    out.total.num_gt += q.num_gt;
    out.total.num_positive += q.num_positive;
    out.total.tp += q.tp;
    out.total.num_ignored += q.num_ignored;
    out.total.ignored_on_missed_gt += q.ignored_on_missed_gt;
  }
  finish(out.total);
  return out;
}

}  // namespace stal3d::trainers
