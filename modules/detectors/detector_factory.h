#pragma once
// The detectors a model config can name in "detector", and the one place that builds them.

#include <string>
#include <vector>

#include "stal3d/modules/detectors/detector.h"
#include "stal3d/modules/detectors/pv_rcnn.h"
#include "stal3d/modules/detectors/second_iou.h"

namespace stal3d::nn {

// The names make_detector accepts, in registration order.
std::vector<std::string> detector_names();

// Throws, listing the known names, for an unknown one. `options` holds the parts every detector
// has (voxel grid, backbones, anchor head, proposals, post-processing); `pv_rcnn` what PV-RCNN adds.
Detector make_detector(const std::string& name, const SecondIoUOptions& options,
                       const PVRCNNPartsOptions& pv_rcnn = {});

}  // namespace stal3d::nn
