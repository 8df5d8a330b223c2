#include "stal3d/trainers/adaptation/adaptation_methods.h"

#include "stal3d/config/adversarial_config.h"
#include "stal3d/trainers/adaptation/adversarial_method.h"
#include "stal3d/trainers/adaptation/dsnorm_method.h"
#include "stal3d/trainers/adaptation/sfm_method.h"

namespace stal3d::trainers {
namespace {

using Factory = std::unique_ptr<AdaptationMethod> (*)(const config::ExperimentConfig&, const nn::SecondIoU&);

std::unique_ptr<AdaptationMethod> adversarial(const config::ExperimentConfig& cfg, const nn::SecondIoU& model) {
  if (cfg.adapt.adversarial.is_null()) return nullptr;
  return std::make_unique<AdversarialMethod>(config::parse_adversarial_config(
      cfg.adapt.adversarial, cfg.name + ": adapt.adversarial", model->backbone_2d->output_channels(),
      model->dense_head->num_anchors_per_location()));
}

std::unique_ptr<AdaptationMethod> dsnorm(const config::ExperimentConfig& cfg, const nn::SecondIoU&) {
  return cfg.adapt.dsnorm ? std::make_unique<DsNormMethod>() : nullptr;
}

std::unique_ptr<AdaptationMethod> sfm(const config::ExperimentConfig& cfg, const nn::SecondIoU&) {
  if (cfg.adapt.sfm.is_null()) return nullptr;
  return std::make_unique<SfmMethod>(config::parse_sfm_config(cfg.adapt.sfm, cfg.name + ": adapt.sfm"));
}

// One line per method. The order is the order of their calls (and of the tensors synchronised).
constexpr Factory kMethods[] = {adversarial, dsnorm, sfm};

}  // namespace

AdaptationMethods make_adaptation_methods(const config::ExperimentConfig& cfg, const nn::SecondIoU& model) {
  AdaptationMethods methods;
  if (!cfg.adapt.enabled) return methods;
  for (Factory make : kMethods) {
    if (std::unique_ptr<AdaptationMethod> m = make(cfg, model)) methods.push_back(std::move(m));
  }
  return methods;
}

}  // namespace stal3d::trainers
