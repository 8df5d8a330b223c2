#include "stal3d/modules/losses/loss_composer.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>
#include <vector>

#include "stal3d/modules/roi_heads/pvrcnn_head_loss.h"

namespace stal3d::nn {
namespace {

void check_weight(double w, const char* name) {
  TORCH_CHECK(std::isfinite(w) && w >= 0, "loss weights: ", name, " must be a finite value >= 0, got ", w);
}

}  // namespace

void validate(const DetectionLossWeights& w) {
  check_weight(w.cls, "cls_weight");
  check_weight(w.loc, "loc_weight");
  check_weight(w.dir, "dir_weight");
  check_weight(w.iou, "iou_loss_weight");
  for (double c : w.code) check_weight(c, "code_weights");
  check_weight(w.point_cls, "point_cls_weight");
  check_weight(w.refine_reg, "rcnn_reg_weight");
  check_weight(w.refine_corner, "rcnn_corner_weight");
  for (double c : w.refine_code) check_weight(c, "rcnn_code_weights");
}

at::Tensor WeightedLosses::total() const {
  at::Tensor sum = cls + loc + dir + iou;
  if (point.defined()) sum = sum + point;
  if (refine.defined()) sum = sum + refine;
  return sum;
}

LossComposer::LossComposer(DetectionLossWeights detection, DomainLossWeights source, DomainLossWeights target)
    : detection_(detection), source_(source), target_(target) {
  validate(detection_);
}

WeightedLosses LossComposer::weigh(const DomainLossTerms& t, bool target) const {
  const DomainLossWeights& d = domain(target);
  const DetectionLossWeights& w = detection_;
  std::vector<double> code(7);
  for (size_t i = 0; i < 7; ++i) code[i] = w.code[i] * d.code_mask[i];
  const at::Tensor code_weights = at::tensor(code, at::kDouble).to(t.loc.scalar_type());
  WeightedLosses out;
  out.cls = t.cls * ((d.cls_on ? w.cls : 0.0) * d.cls * d.weight);
  out.loc = (t.loc * code_weights).sum() * (w.loc * d.box * d.weight);
  out.dir = t.dir * (w.dir * d.box * d.weight);
  out.iou = t.iou * (w.iou * d.iou * d.weight);
  if (t.point_cls.defined()) out.point = t.point_cls * ((d.cls_on ? w.point_cls : 0.0) * d.cls * d.weight);
  if (t.refine_loc.defined()) {
    TORCH_CHECK(t.refine_corner.defined(), "LossComposer: refine_loc without refine_corner");
    std::vector<double> refine_code(7);
    for (size_t i = 0; i < 7; ++i) refine_code[i] = w.refine_code[i] * d.code_mask[i];
    PVRCNNLoss refine;
    refine.cls = at::zeros({1}, t.refine_loc.options());
    refine.reg = t.refine_loc.view({1, 7});
    refine.corner = t.refine_corner.view({1});
    const at::Tensor mask = at::tensor(refine_code, at::kDouble).to(t.refine_loc.scalar_type()).view({1, 7});
    out.refine =
        weigh_refinement_loss(refine, mask, 0.0, w.refine_reg, w.refine_corner).squeeze(0) * (d.box * d.weight);
  }
  return out;
}

void LossComposer::set_method_weight(const std::string& method, double weight) {
  check_weight(weight, (method + ".loss_weight").c_str());
  method_weights_[method] = weight;
}

at::Tensor LossComposer::weigh_method(const std::string& method, const at::Tensor& loss) const {
  const auto it = method_weights_.find(method);
  return it == method_weights_.end() ? loss : loss * it->second;
}

at::Tensor LossComposer::total(const DetectorLosses& losses) const {
  return weigh(losses.source, false).total() + weigh(losses.target, true).total();
}

}  // namespace stal3d::nn
