#include "stal3d/trainers/pseudo_label/memory_bank.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <set>

#include "stal3d/ops/iou3d.h"

namespace stal3d::trainers {
namespace {

PseudoBoxes clone(const PseudoBoxes& p) {
  return {p.boxes.contiguous().clone(),      p.classes.contiguous().clone(),
          p.scores.contiguous().clone(),     p.cls_scores.contiguous().clone(),
          p.iou_scores.contiguous().clone(), p.counters.contiguous().clone()};
}

// consistency_ensemble for the boxes of one class.
// A round without fresh boxes of the class. The reference returns early: everything ages, nothing
// is ignored or removed here (unless vote_on_empty).
PseudoBoxes age_all(const PseudoBoxes& a, const MemoryBankOptions& o, MergeStats& st) {
  PseudoBoxes out = clone(a);
  out.counters += 1;
  st.missed += a.size();
  if (!o.vote_on_empty || !o.voting || out.empty()) return out;
  const at::Tensor aged = out.counters.ge(o.ignore_after).logical_and(out.classes.gt(0));
  st.aged_ignored += aged.logical_and(out.counters.lt(o.remove_after)).sum().item<int64_t>();
  out.classes = at::where(aged, -out.classes, out.classes);
  const at::Tensor keep = out.counters.lt(o.remove_after);
  st.removed += out.size() - keep.sum().item<int64_t>();
  return out.index_select(keep.nonzero().view({-1}));
}

// Memory voting over the bank's rows after matching: a box missed remove_after rounds in a row goes,
// one missed ignore_after rounds becomes ignored (negative class). Returns the rows kept.
std::vector<int64_t> vote(int64_t n, const int64_t* counter, int64_t* cls, const MemoryBankOptions& o,
                          MergeStats& st) {
  std::vector<int64_t> keep;
  for (int64_t i = 0; i < n; ++i) {
    if (o.voting && counter[i] >= o.remove_after) {
      ++st.removed;
      continue;
    }
    if (o.voting && counter[i] >= o.ignore_after && cls[i] > 0) {
      cls[i] = -cls[i];
      ++st.aged_ignored;
    }
    keep.push_back(i);
  }
  return keep;
}

PseudoBoxes merge_class(const PseudoBoxes& a, const PseudoBoxes& b, const MemoryBankOptions& o, MergeStats& st) {
  if (b.empty()) return age_all(a, o, st);
  if (a.empty()) {
    st.added += b.size();
    return clone(b);
  }
  const int64_t n = a.size(), m = b.size();
  const at::Tensor iou = ops::boxes_iou_3d(a.boxes.contiguous(), b.boxes.contiguous());  // [N, M]
  const auto [best_a, match_a] = iou.max(1);
  const auto best_b = std::get<0>(iou.max(0));
  const at::Tensor best_a_c = best_a.contiguous(), match_a_c = match_a.to(at::kLong).contiguous();
  const at::Tensor best_b_c = best_b.contiguous();
  const float* ia = best_a_c.data_ptr<float>();
  const int64_t* ja = match_a_c.data_ptr<int64_t>();
  const float* ib = best_b_c.data_ptr<float>();

  PseudoBoxes out = clone(a);
  const PseudoBoxes bc = clone(b);
  float* box = out.boxes.data_ptr<float>();
  int64_t* cls = out.classes.data_ptr<int64_t>();
  float* score = out.scores.data_ptr<float>();
  float* cls_score = out.cls_scores.data_ptr<float>();
  float* iou_score = out.iou_scores.data_ptr<float>();
  int64_t* counter = out.counters.data_ptr<int64_t>();
  const float* b_box = bc.boxes.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    if (ia[i] >= o.iou_thresh) {
      const int64_t j = ja[i];
      ++st.matched;
      if (bc.scores.data_ptr<float>()[j] > score[i]) {
        ++st.replaced;
        for (int k = 0; k < 7; ++k) box[i * 7 + k] = b_box[j * 7 + k];
        cls[i] = bc.classes.data_ptr<int64_t>()[j];
        score[i] = bc.scores.data_ptr<float>()[j];
        cls_score[i] = bc.cls_scores.data_ptr<float>()[j];
        iou_score[i] = bc.iou_scores.data_ptr<float>()[j];
      }
      counter[i] = 0;
    } else {
      // Without voting the reference leaves a missed box as it is, counter included.
      if (o.voting) ++counter[i];
      ++st.missed;
    }
  }
  const std::vector<int64_t> keep = vote(n, counter, cls, o, st);
  std::vector<int64_t> added;
  for (int64_t j = 0; j < m; ++j)
    if (ib[j] < o.iou_thresh) added.push_back(j);
  st.added += static_cast<int64_t>(added.size());
  return concat({out.index_select(at::tensor(keep, at::kLong)), bc.index_select(at::tensor(added, at::kLong))});
}

std::set<int64_t> class_ids(const PseudoBoxes& p) {
  std::set<int64_t> ids;
  if (p.empty()) return ids;
  const at::Tensor c = p.classes.abs().contiguous();
  const int64_t* d = c.data_ptr<int64_t>();
  for (int64_t i = 0; i < c.size(0); ++i) ids.insert(d[i]);
  return ids;
}

PseudoBoxes of_class(const PseudoBoxes& p, int64_t cls) {
  if (p.empty()) return PseudoBoxes::make_empty();
  return p.index_select(p.classes.abs().eq(cls).nonzero().view({-1}));
}

}  // namespace

MergeStats& MergeStats::operator+=(const MergeStats& o) {
  matched += o.matched;
  replaced += o.replaced;
  missed += o.missed;
  aged_ignored += o.aged_ignored;
  removed += o.removed;
  added += o.added;
  return *this;
}

void validate(const MemoryBankOptions& o) {
  TORCH_CHECK(o.iou_thresh > 0 && o.iou_thresh <= 1, "memory bank: iou_thresh must lie in (0, 1], got ",
              o.iou_thresh);
  TORCH_CHECK(o.ignore_after >= 0 && o.remove_after >= 1 && o.ignore_after <= o.remove_after,
              "memory bank: expected 0 <= ignore_after <= remove_after and remove_after >= 1, got ignore_after ",
              o.ignore_after, " and remove_after ", o.remove_after);
}

PseudoBoxes merge_memory(const PseudoBoxes& stored, const PseudoBoxes& fresh, const MemoryBankOptions& o,
                         MergeStats* stats) {
  stored.check("merge_memory: stored");
  fresh.check("merge_memory: fresh");
  MergeStats local;
  std::set<int64_t> classes = class_ids(stored);
  const std::set<int64_t> fresh_classes = class_ids(fresh);
  classes.insert(fresh_classes.begin(), fresh_classes.end());
  std::vector<PseudoBoxes> parts;
  for (int64_t c : classes) parts.push_back(merge_class(of_class(stored, c), of_class(fresh, c), o, local));
  if (stats) *stats += local;
  return concat(parts);
}

MemoryBank::MemoryBank(MemoryBankOptions options) : options_(options) { validate(options_); }

const MemoryRoundStats& MemoryBank::update(int64_t round, PseudoLabelMap fresh) {
  TORCH_CHECK(round >= 0 && round > round_, "MemoryBank::update: rounds must increase, got round ", round,
              " after round ", round_);
  MemoryRoundStats st;
  st.round = round;
  for (const auto& [id, boxes] : fresh) {
    boxes.check("MemoryBank::update: frame " + id);
    st.fresh_positive += boxes.num_positive();
    st.fresh_ignored += boxes.num_ignored();
  }
  st.merged = options_.enabled && round > 0 && !labels_.empty();
  if (!st.merged) {
    labels_ = std::move(fresh);
  } else {
    PseudoLabelMap merged;
    const PseudoBoxes none = PseudoBoxes::make_empty();
    for (const auto& [id, boxes] : fresh) {
      const auto it = labels_.find(id);
      merged[id] = merge_memory(it == labels_.end() ? none : it->second, boxes, options_, &st.merge);
    }
    for (const auto& [id, boxes] : labels_)
      if (!fresh.count(id)) merged[id] = merge_memory(boxes, none, options_, &st.merge);
    labels_ = std::move(merged);
  }
  for (auto& [id, boxes] : labels_) {
    if (!boxes.boxes.defined()) boxes = PseudoBoxes::make_empty();
    st.positive += boxes.num_positive();
    st.ignored += boxes.num_ignored();
  }
  st.frames = static_cast<int64_t>(labels_.size());
  round_ = round;
  history_.push_back(st);
  return history_.back();
}

void MemoryBank::restore(int64_t round, PseudoLabelMap labels) {
  TORCH_CHECK(round >= 0, "MemoryBank::restore: round must be >= 0, got ", round);
  for (auto& [id, boxes] : labels) {
    boxes.check("MemoryBank::restore: frame " + id);
    if (!boxes.boxes.defined()) boxes = PseudoBoxes::make_empty();
  }
  labels_ = std::move(labels);
  round_ = round;
  history_.clear();
}

const PseudoBoxes* MemoryBank::find(const std::string& frame_id) const {
  const auto it = labels_.find(frame_id);
  return it == labels_.end() ? nullptr : &it->second;
}

}  // namespace stal3d::trainers
