#include "stal3d/trainers/adaptation/adversarial_method.h"

namespace stal3d::trainers {

MethodLoss AdversarialMethod::loss(const DomainPass& pass) {
  MethodLoss out;
  if (!active_) return out;
  nn::AlignmentInputs in;
  in.spatial_features_2d = pass.output.spatial_features_2d;
  in.cls_map = pass.output.cls_map;
  in.cls_preds = pass.output.cls_preds;
  in.box_preds = pass.output.box_preds;
  in.anchors = pass.output.anchors;
  in.is_target = pass.batch.is_target;
  in.progress = pass.progress;
  const nn::AlignmentOutput adv = module_->forward(in);
  out.loss = adv.loss;
  out.loss_name = "adv";
  if (adv.domain_accuracy.defined()) out.logged["domain_acc"] = adv.domain_accuracy.item<double>();
  if (adv.source_disparity.defined())
    out.logged["rg_disparity"] = (pass.target ? adv.target_disparity : adv.source_disparity).item<double>();
  return out;
}

}  // namespace stal3d::trainers
