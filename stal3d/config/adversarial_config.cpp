#include "stal3d/config/adversarial_config.h"

#include <c10/util/Exception.h>

#include <cmath>
#include <utility>
#include <vector>

namespace stal3d::config {
namespace {

// "<file>: key" at the root, "<path>.key" below (as io::JsonObject names keys).
// Reads a string key restricted to `choices`; the error lists them.
template <typename E>
E choice(io::JsonObject& o, const std::string& key, E fallback, const std::vector<std::pair<std::string, E>>& choices) {
  if (!o.has(key)) return fallback;
  const std::string v = o.require<std::string>(key);
  std::string names;
  for (const auto& [name, value] : choices) {
    if (name == v) return value;
    names += (names.empty() ? "" : ", ") + name;
  }
  TORCH_CHECK(false, o.where(key), ": expected one of ", names, ", got '", v, "'");
  return fallback;
}

SfmDomainSwitches switches(io::JsonObject o) {
  SfmDomainSwitches s;
  s.cls = o.get<bool>("cls", s.cls);
  s.reg = o.get<bool>("reg", s.reg);
  s.size_filter = o.get<bool>("size_filter", s.size_filter);
  o.finish();
  return s;
}

}  // namespace

AdversarialConfig parse_adversarial_config(io::JsonObject o, int64_t in_channels, int64_t anchors_per_location) {
  AdversarialConfig c{nn::AdversarialAlignmentOptions{nn::DomainClassifierOptions(in_channels)}};
  nn::AdversarialAlignmentOptions& a = c.alignment;
  const double inf = INFINITY;
  c.loss_weight = o.number_in("loss_weight", c.loss_weight, 0, inf);
  a.weighting(choice<nn::AlignmentWeighting>(o, "weighting", a.weighting(),
                                             {{"frs", nn::AlignmentWeighting::kFrs},
                                              {"uniform", nn::AlignmentWeighting::kUniform},
                                              {"channel_attention", nn::AlignmentWeighting::kChannelAttention}}));
  a.topk(o.number_in("topk", a.topk(), 0, 1));
  a.beta(o.number_in("beta", a.beta(), 0, inf));
  a.normaliser(choice<nn::AlignmentNormaliser>(o, "normaliser", a.normaliser(),
                                               {{"weight_sum", nn::AlignmentNormaliser::kWeightSum},
                                                {"locations", nn::AlignmentNormaliser::kLocations},
                                                {"none", nn::AlignmentNormaliser::kNone}}));
  if (o.has("classifier")) {
    io::JsonObject c = o.object("classifier");
    nn::DomainClassifierOptions d(in_channels);
    d.hidden_channels(c.get<std::vector<int64_t>>("hidden_channels", d.hidden_channels()));
    // The default kernels (3 then 1x1s) follow the number of hidden layers unless given.
    std::vector<int64_t> kernels(d.hidden_channels().size() + 1, 1);
    kernels[0] = 3;
    d.kernel_sizes(c.get<std::vector<int64_t>>("kernel_sizes", kernels));
    c.finish();
    try {
      nn::validate(d);
    } catch (const c10::Error& e) {
      TORCH_CHECK(false, c.path(), ": ", e.what_without_backtrace());
    }
    a.classifier(d);
  }
  if (o.has("grl")) {
    io::JsonObject g = o.object("grl");
    nn::GrlScheduleOptions s;
    s.schedule(choice<nn::GrlSchedule>(g, "schedule", s.schedule(),
                                       {{"fixed", nn::GrlSchedule::kFixed}, {"dann", nn::GrlSchedule::kDann}}));
    s.lambda(g.number_in("lambda", s.lambda(), 0, inf));
    g.finish();
    a.grl(s);
  }
  a.space(choice<nn::AlignmentSpace>(o, "space", a.space(),
                                     {{"features", nn::AlignmentSpace::kFeatures},
                                      {"regressor", nn::AlignmentSpace::kRegressor}}));
  nn::RegressorAlignmentOptions r(in_channels, anchors_per_location);
  if (o.has("regressor")) {
    io::JsonObject g = o.object("regressor");
    TORCH_CHECK(a.space() == nn::AlignmentSpace::kRegressor, g.path(),
                ": only read with \"space\": \"regressor\" (this block aligns the features)");
    r.hidden_channels(g.get<std::vector<int64_t>>("hidden_channels", r.hidden_channels()));
    r.anchors_per_sample(g.get<int64_t>("anchors_per_sample", r.anchors_per_sample()));
    r.margin(g.number_in("margin", r.margin(), 0, inf));
    g.finish();
    try {
      nn::validate(r);
    } catch (const c10::Error& e) {
      TORCH_CHECK(false, g.path(), ": ", e.what_without_backtrace());
    }
  }
  a.regressor(r);
  o.finish();
  try {
    nn::validate(a);
  } catch (const c10::Error& e) {
    TORCH_CHECK(false, o.path(), ": ", e.what_without_backtrace());
  }
  return c;
}

AdversarialConfig parse_adversarial_config(const nlohmann::json& block, const std::string& source,
                                           int64_t in_channels, int64_t anchors_per_location) {
  return parse_adversarial_config(io::JsonObject(block, source + ":"), in_channels, anchors_per_location);
}

SfmConfig parse_sfm_config(io::JsonObject o) {
  SfmConfig s;
  if (o.has("source")) s.source = switches(o.object("source"));
  if (o.has("target")) s.target = switches(o.object("target"));
  o.finish();
  return s;
}

SfmConfig parse_sfm_config(const nlohmann::json& block, const std::string& source) {
  return parse_sfm_config(io::JsonObject(block, source + ":"));
}

nn::CodeWeights sfm_code_mask(const SfmDomainSwitches& s) {
  if (!s.reg) return nn::CodeWeights{0, 0, 0, 0, 0, 0, 0};
  return s.size_filter ? nn::scale_filtered_code_weights() : nn::CodeWeights{1, 1, 1, 1, 1, 1, 1};
}

void apply_sfm(const SfmDomainSwitches& sfm, nn::DomainLossWeights& weights) {
  weights.code_mask = sfm_code_mask(sfm);
  weights.cls_on = sfm.cls;
}

}  // namespace stal3d::config
