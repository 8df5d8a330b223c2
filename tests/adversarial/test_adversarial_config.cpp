// The "adversarial" and "sfm" experiment blocks: values reach the typed options, and every bad
// value or unknown key is an error that names its key path.
#include <gtest/gtest.h>

#include "stal3d/config/adversarial_config.h"
#include "support.h"

namespace stal3d::test {
namespace {

using nlohmann::json;

TEST(AdversarialConfig, ParsesEveryField) {
  const json j = json::parse(R"({
    "_comment": "BS-AL, CA ablation",
    "loss_weight": 0.5, "weighting": "channel_attention", "topk": 0.1, "beta": 4,
    "normaliser": "none",
    "classifier": {"hidden_channels": [64], "kernel_sizes": [3, 1]},
    "grl": {"schedule": "dann", "lambda": 0.8}})");
  const config::AdversarialConfig c = config::parse_adversarial_config(j, "exp.json", 512, 2);
  EXPECT_EQ(c.loss_weight, 0.5);
  const nn::AdversarialAlignmentOptions& o = c.alignment;
  EXPECT_EQ(o.weighting(), nn::AlignmentWeighting::kChannelAttention);
  EXPECT_EQ(o.topk(), 0.1);
  EXPECT_EQ(o.beta(), 4.0);
  EXPECT_EQ(o.normaliser(), nn::AlignmentNormaliser::kNone);
  EXPECT_EQ(o.classifier().in_channels(), 512);
  EXPECT_EQ(o.classifier().hidden_channels(), (std::vector<int64_t>{64}));
  EXPECT_EQ(o.classifier().kernel_sizes(), (std::vector<int64_t>{3, 1}));
  EXPECT_EQ(o.grl().schedule(), nn::GrlSchedule::kDann);
  EXPECT_EQ(o.grl().lambda(), 0.8);
}

TEST(AdversarialConfig, DefaultsAreThePapersBsAl) {
  const config::AdversarialConfig d = config::parse_adversarial_config(json::object(), "exp.json", 128, 2);
  const nn::AdversarialAlignmentOptions& o = d.alignment;
  EXPECT_EQ(o.weighting(), nn::AlignmentWeighting::kFrs);
  EXPECT_EQ(o.topk(), 0.2);
  EXPECT_EQ(o.normaliser(), nn::AlignmentNormaliser::kWeightSum);
  EXPECT_EQ(d.loss_weight, 1.0);
  // Hidden layers without kernel sizes: a 3x3 first, 1x1 after.
  const auto c = config::parse_adversarial_config(json::parse(R"({"classifier": {"hidden_channels": [8, 8, 8]}})"),
                                                  "exp.json", 16, 2).alignment;
  EXPECT_EQ(c.classifier().kernel_sizes(), (std::vector<int64_t>{3, 1, 1, 1}));
}

TEST(AdversarialConfig, ErrorsNameTheKey) {
  auto parse = [](const char* text) { return config::parse_adversarial_config(json::parse(text), "exp.json", 64, 2); };
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"topk_ratio": 0.2})"), "exp.json: topk_ratio: unknown key");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"weighting": "frs2"})"),
                            "exp.json: weighting: expected one of frs, uniform, channel_attention, got 'frs2'");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"normaliser": 1})"), "exp.json: normaliser: expected a string");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"topk": 1.5})"), "exp.json: topk: expected a number in [0, 1], got 1.5");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"grl": {"schedule": "linear"}})"),
                            "exp.json: grl.schedule: expected one of fixed, dann, got 'linear'");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"grl": {"lambda": -1}})"), "exp.json: grl.lambda: expected a number in [0,");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"grl": {"lamda": 1}})"), "exp.json: grl.lamda: unknown key");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"classifier": {"hidden_channels": [8], "kernel_sizes": [2, 1]}})"),
                            "exp.json: classifier: DomainClassifierOptions: kernel_sizes[0] must be odd");
  // Inside a bigger file the path carries the block's name.
  const json exp = json::parse(R"({"adversarial": {"beta": -2}})");
  io::JsonObject root(exp, "stal3d.json:");
  STAL3D_EXPECT_THROWS_WITH(config::parse_adversarial_config(root.object("adversarial"), 64, 2),
                            "stal3d.json: adversarial.beta: expected a number in [0,");
}

TEST(AdversarialConfig, RegressorAlignmentTakesTheModelsShape) {
  const json j = json::parse(R"({"space": "regressor", "loss_weight": 0.5,
                                 "regressor": {"hidden_channels": [32, 16], "anchors_per_sample": 20, "margin": 2}})");
  const nn::AdversarialAlignmentOptions o = config::parse_adversarial_config(j, "exp.json", 128, 6).alignment;
  EXPECT_EQ(o.space(), nn::AlignmentSpace::kRegressor);
  EXPECT_EQ(o.regressor().in_channels(), 128);
  EXPECT_EQ(o.regressor().anchors_per_location(), 6);
  EXPECT_EQ(o.regressor().hidden_channels(), (std::vector<int64_t>{32, 16}));
  EXPECT_EQ(o.regressor().anchors_per_sample(), 20);
  EXPECT_EQ(o.regressor().margin(), 2.0);
  nn::AdversarialAlignment m(o);
  EXPECT_FALSE(m->classifier) << "RG_AL has no domain classifier";
  EXPECT_EQ(m->regressor->forward(at::zeros({1, 128, 2, 3})).sizes(), (at::IntArrayRef{1, 2 * 3 * 6, 6}));
  EXPECT_EQ(config::parse_adversarial_config(json::object(), "exp.json", 8, 2).alignment.space(),
            nn::AlignmentSpace::kFeatures);

  auto parse = [](const char* text) { return config::parse_adversarial_config(json::parse(text), "exp.json", 64, 2); };
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"space": "boxes"})"),
                            "exp.json: space: expected one of features, regressor, got 'boxes'");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"regressor": {"margin": 1}})"),
                            "exp.json: regressor: only read with \"space\": \"regressor\"");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"space": "regressor", "regressor": {"margin": -1}})"),
                            "exp.json: regressor.margin: expected a number in [0,");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"space": "regressor", "regressor": {"anchors_per_sample": 0}})"),
                            "exp.json: regressor: RegressorAlignmentOptions: anchors_per_sample must be positive");
  STAL3D_EXPECT_THROWS_WITH(parse(R"({"space": "regressor", "regressor": {"margn": 1}})"),
                            "exp.json: regressor.margn: unknown key");
}

TEST(SfmConfig, SwitchesReachTheDomainLossWeights) {
  const json j = json::parse(R"({"source": {"cls": true, "reg": true, "size_filter": true},
                                 "target": {"cls": false, "reg": true, "size_filter": true}})");
  const config::SfmConfig s = config::parse_sfm_config(j, "exp.json");
  nn::DomainLossWeights src, tgt;
  src.weight = 0.5;  // the SRC/TAR weights are not the SFM's to change
  config::apply_sfm(s.source, src);
  config::apply_sfm(s.target, tgt);
  EXPECT_EQ(src.code_mask, (nn::CodeWeights{1, 1, 1, 0, 0, 0, 1}));
  EXPECT_EQ(tgt.code_mask, (nn::CodeWeights{1, 1, 1, 0, 0, 0, 1}));
  EXPECT_TRUE(src.cls_on);
  EXPECT_FALSE(tgt.cls_on);
  EXPECT_EQ(src.weight, 0.5);
  const config::SfmConfig off = config::parse_sfm_config(json::parse(R"({"target": {"reg": false}})"), "exp.json");
  config::apply_sfm(off.source, src);
  config::apply_sfm(off.target, tgt);
  EXPECT_EQ(src.code_mask, (nn::CodeWeights{1, 1, 1, 1, 1, 1, 1}));
  EXPECT_EQ(tgt.code_mask, (nn::CodeWeights{0, 0, 0, 0, 0, 0, 0}));
  EXPECT_TRUE(tgt.cls_on);
}

TEST(SfmConfig, ErrorsNameTheKey) {
  STAL3D_EXPECT_THROWS_WITH(config::parse_sfm_config(json::parse(R"({"target": {"size": true}})"), "exp.json"),
                            "exp.json: target.size: unknown key");
  STAL3D_EXPECT_THROWS_WITH(config::parse_sfm_config(json::parse(R"({"source": {"cls": 1}})"), "exp.json"),
                            "exp.json: source.cls: expected a boolean");
  STAL3D_EXPECT_THROWS_WITH(config::parse_sfm_config(json::parse(R"({"both": {}})"), "exp.json"),
                            "exp.json: both: unknown key");
}

}  // namespace
}  // namespace stal3d::test
