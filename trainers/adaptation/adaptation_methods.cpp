#include "stal3d/trainers/adaptation/adaptation_methods.h"

#include "stal3d/trainers/adaptation/adversarial_method.h"
#include "stal3d/trainers/adaptation/dsnorm_method.h"
#include "stal3d/trainers/adaptation/sfm_method.h"

namespace stal3d::trainers {
namespace {

using Factory = std::unique_ptr<AdaptationMethod> (*)(const config::AdaptConfig&);

std::unique_ptr<AdaptationMethod> adversarial(const config::AdaptConfig& a) {
  return a.adversarial ? std::make_unique<AdversarialMethod>(*a.adversarial) : nullptr;
}

std::unique_ptr<AdaptationMethod> dsnorm(const config::AdaptConfig& a) {
  return a.dsnorm ? std::make_unique<DsNormMethod>() : nullptr;
}

std::unique_ptr<AdaptationMethod> sfm(const config::AdaptConfig& a) {
  return a.sfm ? std::make_unique<SfmMethod>(*a.sfm) : nullptr;
}

// One line per method. The order is the order of their calls (and of the tensors synchronised).
constexpr Factory kMethods[] = {adversarial, dsnorm, sfm};

}  // namespace

AdaptationMethods make_adaptation_methods(const config::AdaptConfig& adapt) {
  AdaptationMethods methods;
  if (!adapt.enabled) return methods;
  for (Factory make : kMethods) {
    if (std::unique_ptr<AdaptationMethod> m = make(adapt)) methods.push_back(std::move(m));
  }
  return methods;
}

}  // namespace stal3d::trainers
