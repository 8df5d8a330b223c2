#include "stal3d/trainers/pseudo_label/pseudo_label_set.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace stal3d::trainers {

int64_t PseudoBoxes::size() const { return boxes.defined() ? boxes.size(0) : 0; }

int64_t PseudoBoxes::num_positive() const {
  return empty() ? 0 : classes.gt(0).sum().item<int64_t>();
}

int64_t PseudoBoxes::num_ignored() const {
  return empty() ? 0 : classes.lt(0).sum().item<int64_t>();
}

PseudoBoxes PseudoBoxes::make_empty() {
  const auto f = at::TensorOptions().dtype(at::kFloat);
  const auto l = at::TensorOptions().dtype(at::kLong);
  return {at::zeros({0, 7}, f), at::zeros({0}, l), at::zeros({0}, f),
          at::zeros({0}, f),    at::zeros({0}, f), at::zeros({0}, l)};
}

PseudoBoxes PseudoBoxes::index_select(const at::Tensor& index) const {
  if (!boxes.defined()) return make_empty().index_select(index);
  return {boxes.index_select(0, index),      classes.index_select(0, index),
          scores.index_select(0, index),     cls_scores.index_select(0, index),
          iou_scores.index_select(0, index), counters.index_select(0, index)};
}

void PseudoBoxes::check(const std::string& where) const {
  if (!boxes.defined()) {
    TORCH_CHECK(!classes.defined() && !scores.defined() && !cls_scores.defined() && !iou_scores.defined() &&
                    !counters.defined(),
                where, ": boxes undefined but other fields set");
    return;
  }
  TORCH_CHECK(boxes.dim() == 2 && boxes.size(1) == 7 && boxes.scalar_type() == at::kFloat, where,
              ": boxes must be float32 [M, 7], got ", boxes.scalar_type(), " ", boxes.sizes());
  const int64_t m = boxes.size(0);
  auto check_1d = [&](const at::Tensor& t, const char* name, at::ScalarType dtype) {
    TORCH_CHECK(t.defined() && t.dim() == 1 && t.size(0) == m && t.scalar_type() == dtype, where, ": ", name,
                " must be ", dtype, " [", m, "], got ",
                t.defined() ? std::string(c10::toString(t.scalar_type())) : std::string("undefined"), " ",
                t.defined() ? t.sizes() : at::IntArrayRef{});
  };
  check_1d(classes, "classes", at::kLong);
  check_1d(scores, "scores", at::kFloat);
  check_1d(cls_scores, "cls_scores", at::kFloat);
  check_1d(iou_scores, "iou_scores", at::kFloat);
  check_1d(counters, "counters", at::kLong);
}

PseudoBoxes concat(const std::vector<PseudoBoxes>& sets) {
  std::vector<at::Tensor> b, c, s, cs, is, n;
  for (const PseudoBoxes& p : sets) {
    if (p.empty()) continue;
    b.push_back(p.boxes);
    c.push_back(p.classes);
    s.push_back(p.scores);
    cs.push_back(p.cls_scores);
    is.push_back(p.iou_scores);
    n.push_back(p.counters);
  }
  if (b.empty()) return PseudoBoxes::make_empty();
  return {at::cat(b), at::cat(c), at::cat(s), at::cat(cs), at::cat(is), at::cat(n)};
}

}  // namespace stal3d::trainers
