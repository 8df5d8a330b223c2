// Pseudo-label thresholds calibrated on labelled data (the source_precision rule): the score at a
// precision against hand-computed curves and a brute-force search, tie groups, fallbacks, and the
// per-detection matches against the pseudo-label quality counts.

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <optional>
#include <random>

#include "stal3d/trainers/pseudo_label/calibration.h"
#include "stal3d/trainers/pseudo_label/pseudo_label_round.h"
#include "stal3d/trainers/pseudo_label/quality.h"
#include "support.h"
#include "test_files.h"
#include "trainers/pseudo_label_test_utils.h"

namespace stal3d::test {
namespace {

trainers::ClassMatches matches(int64_t cls, int64_t num_gt, const std::vector<std::pair<float, bool>>& d) {
  trainers::ClassMatches m;
  m.cls = cls;
  m.num_gt = num_gt;
  for (const auto& [s, ok] : d) m.detections.push_back({s, ok});
  return m;
}

// Cumulative precision in descending score: 1, 1, 2/3, 3/4, 3/5, 1/2.
const std::vector<std::pair<float, bool>> kCurve = {{0.5f, false}, {0.9f, true}, {0.7f, false},
                                                    {0.8f, true},  {0.4f, false}, {0.6f, true}};

TEST(ScoreAtPrecision, IsTheLowestScoreWhoseDetectionsAboveReachIt) {
  const trainers::ClassMatches m = matches(1, 4, kCurve);
  struct Case {
    double precision, score, reached, recall;
  };
  for (const Case& c : {Case{1.0, 0.8, 1.0, 0.5}, Case{0.8, 0.8, 1.0, 0.5}, Case{0.7, 0.6, 0.75, 0.75},
                        Case{0.6, 0.5, 0.6, 0.75}, Case{0.5, 0.4, 0.5, 0.75}}) {
    SCOPED_TRACE(c.precision);
    const auto p = trainers::score_at_precision(m, c.precision);
    ASSERT_TRUE(p.has_value());
    EXPECT_FLOAT_EQ(p->score, c.score);
    EXPECT_DOUBLE_EQ(p->precision, c.reached);
    EXPECT_DOUBLE_EQ(p->recall, c.recall);
  }
}

TEST(ScoreAtPrecision, NothingWhenNeverThatPreciseOrNoDetections) {
  EXPECT_FALSE(trainers::score_at_precision(matches(1, 3, {{0.9f, false}, {0.2f, true}}), 0.6).has_value());
  EXPECT_FALSE(trainers::score_at_precision(matches(1, 3, {}), 0.1).has_value());
  // No ground truth at all: a detection is never right.
  EXPECT_FALSE(trainers::score_at_precision(matches(1, 0, {{0.9f, false}}), 0.5).has_value());
}

TEST(ScoreAtPrecision, CutsOnlyBetweenWholeTieGroups) {
  // The first two of the 0.7 group would give 1.0, but a threshold of 0.7 keeps all three (2 / 4 right
  // with the 0.9 box): at precision 0.6 only the 0.9 box qualifies.
  const trainers::ClassMatches m = matches(1, 4, {{0.9f, true}, {0.7f, true}, {0.7f, false}, {0.7f, false}});
  const auto p = trainers::score_at_precision(m, 0.6);
  ASSERT_TRUE(p.has_value());
  EXPECT_FLOAT_EQ(p->score, 0.9f);
  EXPECT_DOUBLE_EQ(p->precision, 1.0);
  ASSERT_TRUE(trainers::score_at_precision(m, 0.5).has_value());
  EXPECT_FLOAT_EQ(trainers::score_at_precision(m, 0.5)->score, 0.7f);
}

TEST(ScoreAtPrecision, AgreesWithABruteForceSearchOverEveryThreshold) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<std::pair<float, bool>> d;
    const int n = 1 + static_cast<int>(rng() % 30);
    for (int i = 0; i < n; ++i) {
      // Scores on a coarse grid, so ties happen; right more often at high scores.
      const float s = std::round(u(rng) * 10) / 10;
      d.emplace_back(s, u(rng) < s);
    }
    const double precision = 0.3 + 0.7 * u(rng);
    std::optional<float> expected;
    for (const auto& [t, unused] : d) {
      int64_t kept = 0, right = 0;
      for (const auto& [s, ok] : d)
        if (s >= t) {
          ++kept;
          right += ok;
        }
      if (static_cast<double>(right) / kept >= precision && (!expected || t < *expected)) expected = t;
    }
    const auto got = trainers::score_at_precision(matches(1, n, d), precision);
    SCOPED_TRACE(trial);
    ASSERT_EQ(got.has_value(), expected.has_value());
    if (expected) {
      EXPECT_FLOAT_EQ(got->score, *expected);
    }
  }
}

TEST(PrecisionThresholds, PerClassWithFallbacksAndNegNeverAbovePos) {
  trainers::PseudoLabelThresholds fixed;
  fixed.pos = {0.6, 0.55, 0.55};
  fixed.neg = {0.2, 0.2, 0.2};
  const std::vector<trainers::ClassMatches> m = {
      matches(1, 4, kCurve),                                // both calibrated
      matches(2, 2, {{0.9f, false}, {0.8f, true}}),         // pos (0.8) never reached, neg (0.5) at 0.8
      matches(3, 0, {})};                                   // nothing: both fallback
  const trainers::PrecisionCalibration c = trainers::precision_thresholds(m, {0.8}, {0.5}, fixed);
  EXPECT_EQ(c.thresholds.pos, (std::vector<double>{0.8f, 0.55, 0.55}));
  // Class 2's calibrated neg 0.8 would sit above its fallback pos 0.55: capped there.
  EXPECT_EQ(c.thresholds.neg, (std::vector<double>{0.4f, 0.55, 0.2}));
  ASSERT_EQ(c.classes.size(), 3u);
  EXPECT_TRUE(c.classes[0].pos && c.classes[0].neg);
  EXPECT_FALSE(c.classes[1].pos);
  EXPECT_TRUE(c.classes[1].neg);
  EXPECT_FALSE(c.classes[2].pos || c.classes[2].neg);

  const nlohmann::json j = trainers::calibration_json(c, {"Car", "Pedestrian", "Cyclist"});
  EXPECT_EQ(j["Car"]["num_gt"], 4);
  EXPECT_EQ(j["Car"]["detections"], 6);
  EXPECT_DOUBLE_EQ(j["Car"]["pos"]["recall"].get<double>(), 0.5);
  EXPECT_EQ(j["Pedestrian"]["pos"], "fallback");
  EXPECT_EQ(j["thresholds"]["pos"].get<std::vector<double>>(), c.thresholds.pos);
}

TEST(PrecisionThresholds, BadPrecisionsAreRefusedNamingThem) {
  const std::vector<trainers::ClassMatches> m = {matches(1, 1, {{0.9f, true}})};
  const trainers::PseudoLabelThresholds fixed;
  STAL3D_EXPECT_THROWS_WITH(trainers::precision_thresholds(m, {0.5}, {0.8}, fixed),
                            "need 0 < neg_precision <= pos_precision <= 1, got 0.8 and 0.5");
  STAL3D_EXPECT_THROWS_WITH(trainers::precision_thresholds(m, {0.8}, {0.0}, fixed), "0 < neg_precision");
  STAL3D_EXPECT_THROWS_WITH(trainers::precision_thresholds(m, {0.8, 0.7}, {0.5, 0.5}, fixed),
                            "expected 1 or 1 precision values, got 2");
  STAL3D_EXPECT_THROWS_WITH(trainers::precision_thresholds({}, {0.8}, {0.5}, fixed), "no classes");
}

TEST(PositiveMatches, MarkTheDetectionsTheQualityMeasureCountsAsRight) {
  // Frame a: one car; the 0.9 box overlaps it at IoU 0.6 (< 0.7), the 0.5 box exactly. Frame b: one
  // pedestrian matched at IoU 0.6 (>= 0.5) and an ignored box, which is no positive.
  trainers::PseudoLabelMap labels;
  labels["a"] = make_boxes({{cube(0.5f), 1, 0.9f}, {cube(0), 1, 0.5f}});
  labels["b"] = make_boxes({{cube(10.5f), 2, 0.7f}, {cube(20), -2, 0.8f}});
  trainers::GtBoxMap gt;
  auto one_box = [](float x, int64_t cls) {
    return trainers::GtBoxes{at::tensor(std::vector<float>{x, 0, 0, 2, 2, 2, 0}).view({1, 7}),
                             at::tensor(std::vector<int64_t>{cls})};
  };
  gt["a"] = one_box(0, 1);
  gt["b"] = one_box(10, 2);
  const std::vector<trainers::ClassMatches> m = trainers::positive_matches(labels, gt);
  ASSERT_EQ(m.size(), 3u);
  ASSERT_EQ(m[0].detections.size(), 2u);
  EXPECT_FLOAT_EQ(m[0].detections[0].score, 0.9f);
  EXPECT_FALSE(m[0].detections[0].matched);
  EXPECT_TRUE(m[0].detections[1].matched);
  ASSERT_EQ(m[1].detections.size(), 1u);
  EXPECT_TRUE(m[1].detections[0].matched);
  EXPECT_EQ(m[1].num_gt, 1);
  EXPECT_TRUE(m[2].detections.empty());

  // Random frames: the matched flags add up to the quality measure's true positives.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 6);
  trainers::PseudoLabelMap rl;
  trainers::GtBoxMap rg;
  for (int f = 0; f < 20; ++f) {
    std::vector<Row> rows;
    for (int i = 0; i < 6; ++i) rows.push_back({cube(u(rng), u(rng)), 1 + static_cast<int64_t>(rng() % 3), u(rng) / 6});
    const std::string id = std::to_string(f);
    rl[id] = make_boxes(rows);
    at::Tensor g = at::zeros({3, 7}, at::kFloat);
    for (int k = 0; k < 3; ++k) {
      const auto c = cube(u(rng), u(rng));
      for (int j = 0; j < 7; ++j) g[k][j] = c[static_cast<size_t>(j)];
    }
    rg[id] = trainers::GtBoxes{g, at::tensor(std::vector<int64_t>{1, 2, 1})};
  }
  const auto q = trainers::pseudo_label_quality(rl, rg);
  const auto pm = trainers::positive_matches(rl, rg);
  for (size_t c = 0; c < 3; ++c) {
    int64_t right = 0;
    for (const auto& d : pm[c].detections) right += d.matched;
    EXPECT_EQ(right, q.classes[c].tp) << "class " << c + 1;
    EXPECT_EQ(static_cast<int64_t>(pm[c].detections.size()), q.classes[c].num_positive);
    EXPECT_EQ(pm[c].num_gt, q.classes[c].num_gt);
  }
  EXPECT_GT(q.total.tp, 0) << "the random frames must match something for this check to mean anything";
}

TEST(PrecisionThresholds, TheRoundsUseTheCalibratedValuesOnlyOnceSet) {
  config::PseudoLabelConfig c;
  c.threshold_rule = config::ThresholdRule::kSourcePrecision;
  const std::string dir = fresh_temp_dir("stal3d_calibrated_rounds");
  trainers::PseudoLabelRounds rounds(c, dir);
  EXPECT_FALSE(rounds.has_thresholds());
  STAL3D_EXPECT_THROWS_WITH(rounds.thresholds_for({}, 3), "needs its calibrated thresholds");
  trainers::PseudoLabelThresholds t;
  t.pos = {0.7, 0.5, 0.4};
  t.neg = {0.3, 0.2, 0.1};
  rounds.set_thresholds(t);
  EXPECT_TRUE(rounds.has_thresholds());
  EXPECT_EQ(rounds.thresholds_for({}, 3).pos, t.pos);
  t.neg[0] = 0.9;  // above its pos
  STAL3D_EXPECT_THROWS_WITH(rounds.set_thresholds(t), "class 1 has neg 0.9 above pos 0.7");

  config::PseudoLabelConfig fixed;
  trainers::PseudoLabelRounds fixed_rounds(fixed, dir + "/fixed");
  EXPECT_TRUE(fixed_rounds.has_thresholds());
  STAL3D_EXPECT_THROWS_WITH(fixed_rounds.set_thresholds(t), "for the source_precision rule only");
}

}  // namespace
}  // namespace stal3d::test
