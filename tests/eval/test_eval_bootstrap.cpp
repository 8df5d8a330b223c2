// The frame bootstrap of the AP (eval/bootstrap.h): each resample is the devkit's AP on the drawn
// frames (rebuilt here by hand), a perfect detector on few objects keeps its ceiling on every draw,
// a detector finding half the cars spreads as the binomial count of its hits predicts, and the
// paired difference of two identical sets is 0 on every draw.

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "eval_test_utils.h"
#include "stal3d/eval/bootstrap.h"
#include "support.h"

namespace stal3d::test {
namespace {

// n frames with one valid Car each; the detector finds the car in the frames where `found` says so.
std::vector<data::FrameAnnotations> one_car_frames(int n) {
  std::vector<data::FrameAnnotations> frames;
  for (int i = 0; i < n; ++i) frames.push_back({frame_name(i), {gt_object("Car", 0, 20, {100, 100, 200, 150})}});
  return frames;
}

eval::Predictions finds(const std::vector<data::FrameAnnotations>& gt, const std::function<bool(int)>& found) {
  eval::Predictions p;
  for (size_t i = 0; i < gt.size(); ++i)
    if (found(static_cast<int>(i))) p[gt[i].frame_id] = {detection(gt[i].objects[0], 0.5 + 0.001 * static_cast<double>(i))};
  return p;
}

}  // namespace

TEST(EvalBootstrap, EachResampleIsTheAPOnTheDrawnFrames) {
  const auto gt = one_car_frames(30);
  // A false positive in some frames, a car missed in others.
  eval::Predictions pred = finds(gt, [](int i) { return i % 3 != 0; });
  for (int i = 0; i < 30; i += 4) pred[gt[i].frame_id].push_back(detection(gt_object("Car", 8, 30, {400, 100, 470, 140}), 0.52 + 0.001 * i));
  eval::BootstrapOptions o;
  o.resamples = 12;
  o.seed = 7;
  const eval::BootstrapResult r = eval::bootstrap_ap(gt, {pred}, {}, o);
  const auto draws = eval::bootstrap_draws(30, 12, 7);
  ASSERT_EQ(r.samples[0][1].size(), 12u);
  std::set<double> distinct;
  for (size_t k = 0; k < draws.size(); ++k) {
    // The drawn test set, built by hand: frame j of the draw is a copy of frame draws[k][j].
    std::vector<data::FrameAnnotations> set;
    eval::Predictions p;
    for (size_t j = 0; j < draws[k].size(); ++j) {
      const auto& f = gt[static_cast<size_t>(draws[k][j])];
      set.push_back({"copy" + std::to_string(j), f.objects});
      if (pred.count(f.frame_id)) p["copy" + std::to_string(j)] = pred.at(f.frame_id);
    }
    eval::EvalOptions eo;
    eo.classes = {"Car"};
    const eval::ClassResult& c = eval::evaluate_kitti(set, p, eo).get("Car");
    EXPECT_DOUBLE_EQ(r.samples[0][0][k], c.ap_r40[eval::kMetricBev][1]) << "resample " << k;
    EXPECT_DOUBLE_EQ(r.samples[0][1][k], c.ap_r40[eval::kMetric3d][1]) << "resample " << k;
    distinct.insert(r.samples[0][1][k]);
  }
  EXPECT_GT(distinct.size(), 3u) << "the draws differ";
  const eval::ClassResult& full = eval::evaluate_kitti(gt, pred, {}).get("Car");
  EXPECT_DOUBLE_EQ(r.ap[0][1], full.ap_r40[eval::kMetric3d][1]);
  // The same seed, the same draws; another seed, others.
  EXPECT_EQ(eval::bootstrap_draws(30, 12, 7), draws);
  EXPECT_NE(eval::bootstrap_draws(30, 12, 8), draws);
}

TEST(EvalBootstrap, APerfectDetectorOnFewCarsKeepsItsCeilingOnEveryDraw) {
  // 20 single-car frames: every draw holds 20 valid cars, all found: 100 (20 - 1) / 40 each time.
  const auto gt = one_car_frames(20);
  eval::BootstrapOptions o;
  o.resamples = 25;
  const eval::BootstrapResult r = eval::bootstrap_ap(gt, {perfect_predictions(gt)}, {}, o);
  for (const double v : r.samples[0][1]) EXPECT_NEAR(v, 100.0 * 19 / 40, 1e-9);
  EXPECT_NEAR(r.spread(0)[1].sd, 0, 1e-12);
  EXPECT_NEAR(r.spread(0)[1].lo, 100.0 * 19 / 40, 1e-9);
}

TEST(EvalBootstrap, HalfTheCarsFoundSpreadsAsTheBinomialCountOfHits) {
  // 80 frames, the car found in half of them, no false positive: precision 1 up to the recall the
  // hits reach, so R40 is about the hits' recall, h / 80, with h ~ Binomial(80, 1/2) over the draws:
  // sd 100 sqrt(80 / 4) / 80 = 5.6. The devkit's thresholds round the recall to its 1/40 slots.
  const auto gt = one_car_frames(80);
  eval::BootstrapOptions o;
  o.resamples = 400;
  o.seed = 3;
  const eval::BootstrapResult r = eval::bootstrap_ap(gt, {finds(gt, [](int i) { return i % 2 == 0; })}, {}, o);
  const auto s = r.spread(0)[1];
  EXPECT_GT(s.sd, 4.5);
  EXPECT_LT(s.sd, 6.8);
  EXPECT_NEAR(r.ap[0][1], 50, 2.6);
  EXPECT_LT(s.lo, r.ap[0][1] - 6);
  EXPECT_GT(s.hi, r.ap[0][1] + 6);
}

TEST(EvalBootstrap, PairedDifferencesCancelWhatTheSetsShare) {
  const auto gt = one_car_frames(80);
  const auto half = finds(gt, [](int i) { return i % 2 == 0; });
  // One more car found than `half`: on every draw the difference is small and never negative,
  // while each set alone spreads by several AP.
  const auto more = finds(gt, [](int i) { return i % 2 == 0 || i == 1; });
  eval::BootstrapOptions o;
  o.resamples = 100;
  const eval::BootstrapResult r = eval::bootstrap_ap(gt, {half, half, more}, {}, o);
  for (size_t k = 0; k < 100; ++k) {
    EXPECT_EQ(r.samples[1][1][k], r.samples[0][1][k]);
    EXPECT_GE(r.samples[2][1][k], r.samples[0][1][k]);
  }
  EXPECT_EQ(r.difference_spread(1)[1].sd, 0);
  EXPECT_LT(r.difference_spread(2)[1].sd, 0.3 * r.spread(2)[1].sd);
  EXPECT_NEAR(r.difference(2)[1], r.ap[2][1] - r.ap[0][1], 1e-12);
}

TEST(EvalBootstrap, SpreadOfKnownSamples) {
  const eval::Spread s = eval::spread_of({4, 1, 3, 2, 5});
  EXPECT_NEAR(s.sd, std::sqrt(2.5), 1e-12);
  EXPECT_NEAR(s.lo, 1 + 0.025 * 4, 1e-12);
  EXPECT_NEAR(s.hi, 1 + 0.975 * 4, 1e-12);
  STAL3D_EXPECT_THROWS_WITH(eval::bootstrap_draws(0, 5, 0), "no frames");
  STAL3D_EXPECT_THROWS_WITH(eval::bootstrap_draws(5, 0, 0), "at least one resample");
}

}  // namespace stal3d::test
