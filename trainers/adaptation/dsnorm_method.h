#pragma once
// ST3D++'s domain-specific BatchNorm statistics (adapt.dsnorm): from the start of Stage II each
// BatchNorm-like layer keeps one set of running statistics per domain, selected before every pass,
// pseudo-label round and evaluation (modules/norm/domain_batch_norm.h).

#include <memory>

#include "stal3d/modules/norm/domain_batch_norm.h"
#include "stal3d/trainers/adaptation/adaptation_method.h"

namespace stal3d::trainers {

class DsNormMethod : public AdaptationMethod {
 public:
  std::string name() const override { return "dsnorm"; }
  // "dsnorm_source/<layer>.<buffer>" and "dsnorm_target/...": the names checkpoints have used.
  std::map<std::string, at::Tensor> checkpoint_tensors() const override;
  void restore_tensors(const std::map<std::string, at::Tensor>& tensors) override;
  void average_statistics(const Replicas& replicas) override;
  // Both domains start from the model's statistics (the pre-trained ones).
  void start_adaptation(nn::Detector& model, nn::LossComposer& /*losses*/) override { dsnorm_ = std::make_unique<nn::DomainBatchNorm>(*model); }
  void set_domain(bool target) override;
  // The model part of a checkpoint carries the target statistics (what eval / infer / export read
  // and the run evaluates with), whichever domain's pass came last; the swap is bit-exact.
  void before_save() override;
  void after_save() override;

 private:
  std::unique_ptr<nn::DomainBatchNorm> dsnorm_;  // from the start of Stage II
  nn::Domain live_ = nn::Domain::kTarget;         // the domain active before a save
};

}  // namespace stal3d::trainers
