#pragma once
// The detectors a model config can name in "detector", and the one place that builds them.

#include <string>
#include <vector>

#include "stal3d/modules/detectors/detector.h"
#include "stal3d/modules/detectors/second_iou.h"

namespace stal3d::nn {

// The names make_detector accepts, in registration order.
std::vector<std::string> detector_names();

// Throws, listing the known names, for an unknown one.
Detector make_detector(const std::string& name, const SecondIoUOptions& options);

}  // namespace stal3d::nn
