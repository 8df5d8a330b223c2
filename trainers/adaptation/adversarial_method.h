#pragma once
// The adversarial alignment (adapt.adversarial): BS-AL, the plain F_AL and the CA variant on the
// BEV features, or RG_AL on the box regressor (modules/adversarial/adversarial_alignment.h).

#include "stal3d/config/adversarial_config.h"
#include "stal3d/modules/adversarial/adversarial_alignment.h"
#include "stal3d/trainers/adaptation/adaptation_method.h"

namespace stal3d::trainers {

class AdversarialMethod : public AdaptationMethod {
 public:
  explicit AdversarialMethod(const config::AdversarialConfig& config)
      : module_(config.alignment), loss_weight_(config.loss_weight) {}

  std::string name() const override { return "adversarial"; }
  std::vector<at::Tensor> parameters() const override { return module_->parameters(); }
  std::vector<at::Tensor> buffers() const override { return module_->buffers(); }
  torch::nn::Module* module() override { return module_.get(); }
  void average_statistics(const Replicas& replicas) override { replicas.average(module_->buffers()); }
  void start_adaptation(nn::Detector& /*model*/, nn::LossComposer& losses) override {
    active_ = true;
    losses.set_method_weight(name(), loss_weight_);
  }
  void train() override { module_->train(); }
  MethodLoss loss(const DomainPass& pass) override;

 private:
  nn::AdversarialAlignment module_;
  double loss_weight_;
  bool active_ = false;  // Stage I is source-only pre-training: no alignment there
};

}  // namespace stal3d::trainers
