#pragma once
// The adaptation methods an experiment's adapt block asks for, in a fixed order.

#include <memory>
#include <vector>

#include "stal3d/config/experiment_config.h"
#include "stal3d/trainers/adaptation/adaptation_method.h"

namespace stal3d::trainers {


// Empty when adaptation is off. The blocks were checked when the config was loaded.
AdaptationMethods make_adaptation_methods(const config::AdaptConfig& adapt);

}  // namespace stal3d::trainers
