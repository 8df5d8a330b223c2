#pragma once
// STAL3D's experiment blocks -> typed options:
//   "adversarial": BS-AL (AdversarialAlignmentOptions), e.g.
//     {"loss_weight": 1.0, "weighting": "frs" | "uniform" | "channel_attention", "topk": 0.2, "beta": 2.0,
//      "normaliser": "weight_sum" | "locations" | "none",
//      "classifier": {"hidden_channels": [256, 128], "kernel_sizes": [3, 1, 1]},
//      "grl": {"schedule": "fixed" | "dann", "lambda": 1.0},
//      "space": "features" | "regressor",
//      "regressor": {"hidden_channels": [64], "anchors_per_sample": 64, "margin": 1.0}}
//     space "regressor" is RG_AL (regressor_alignment.h); "regressor" is only read there.
//   "sfm": the Scale Filtering Module's per-domain loss switches, e.g. the paper's STAL3D setting
//     {"source": {"cls": true,  "reg": true, "size_filter": true},
//      "target": {"cls": false, "reg": true, "size_filter": true}}
//     size_filter zeroes the dx, dy, dz regression weights, reg false zeroes all 7 (the direction
//     and IoU terms stay: the paper's SFM ablation switches cls / reg / S_filter only), cls false
//     drops the classification term. Missing keys keep the default (all on, no filtering).
// Every key is optional and strict (unknown keys are errors naming the key path).

#include <nlohmann/json.hpp>

#include <string>

#include "stal3d/io/json_reader.h"
#include "stal3d/modules/adversarial/adversarial_alignment.h"
#include "stal3d/modules/losses/loss_composer.h"

namespace stal3d::config {

// The alignment module's options and the weight of its loss (lambda_5, applied by nn::LossComposer).
struct AdversarialConfig {
  nn::AdversarialAlignmentOptions alignment;
  double loss_weight = 1.0;
};

// `in_channels`: the channels of spatial_features_2d (the model's BEV output) and
// `anchors_per_location`: the anchor head's A, both from the model, never restated in JSON.
AdversarialConfig parse_adversarial_config(io::JsonObject block, int64_t in_channels, int64_t anchors_per_location);
// `source` names the origin in error messages (a file name).
AdversarialConfig parse_adversarial_config(const nlohmann::json& block, const std::string& source,
                                           int64_t in_channels, int64_t anchors_per_location);

struct SfmDomainSwitches {
  bool cls = true;
  bool reg = true;
  bool size_filter = false;
};
struct SfmConfig {
  SfmDomainSwitches source, target;
};

SfmConfig parse_sfm_config(io::JsonObject block);
SfmConfig parse_sfm_config(const nlohmann::json& block, const std::string& source);

// The regression mask of one domain: 0 for the switched-off components, 1 otherwise.
nn::CodeWeights sfm_code_mask(const SfmDomainSwitches& s);
// Sets the SFM switches of one domain's loss weights (classification on, regression mask).
void apply_sfm(const SfmDomainSwitches& sfm, nn::DomainLossWeights& weights);

}  // namespace stal3d::config
