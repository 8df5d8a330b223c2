#pragma once
// The adaptation methods an experiment's adapt block asks for, in a fixed order.

#include <memory>
#include <vector>

#include "stal3d/config/experiment_config.h"
#include "stal3d/trainers/adaptation/adaptation_method.h"

namespace stal3d::trainers {

using AdaptationMethods = std::vector<std::unique_ptr<AdaptationMethod>>;

// Empty when adaptation is off. Config errors name the experiment and the key path.
AdaptationMethods make_adaptation_methods(const config::ExperimentConfig& cfg, const nn::SecondIoU& model);

}  // namespace stal3d::trainers
