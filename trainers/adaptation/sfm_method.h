#pragma once
// STAL3D's Scale Filtering Module (adapt.sfm): per-domain switches of the classification and
// regression terms, the size components of the regression dropped (config/adversarial_config.h).
// The block is parsed once, when the run is prepared; from the start of Stage II it sets the
// stage's loss weights (the detector is not touched).

#include "stal3d/config/adversarial_config.h"
#include "stal3d/trainers/adaptation/adaptation_method.h"

namespace stal3d::trainers {

class SfmMethod : public AdaptationMethod {
 public:
  explicit SfmMethod(config::SfmConfig sfm) : sfm_(sfm) {}
  std::string name() const override { return "sfm"; }
  void start_adaptation(nn::Detector& /*model*/, nn::LossComposer& losses) override {
    config::apply_sfm(sfm_.source, losses.domain(false));
    config::apply_sfm(sfm_.target, losses.domain(true));
  }

 private:
  config::SfmConfig sfm_;
};

}  // namespace stal3d::trainers
