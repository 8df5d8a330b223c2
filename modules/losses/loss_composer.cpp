#include "stal3d/modules/losses/loss_composer.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>
#include <vector>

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
