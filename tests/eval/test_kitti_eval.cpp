// Hand-built scenes whose KITTI AP follows from the protocol on paper: every
// expected number below is derived in the comment next to it, not taken from the implementation.
#include <gtest/gtest.h>

#include "eval_test_utils.h"
#include "stal3d/eval/difficulty.h"
#include "stal3d/eval/kitti_eval.h"
#include "stal3d/eval/overlaps.h"
#include "support.h"

namespace stal3d::test {
namespace {

using eval::kLoose;
using eval::kMetric3d;
using eval::kMetricAos;
using eval::kMetricBbox;
using eval::kMetricBev;
using eval::kStrict;

constexpr double kTol = 1e-9;

// 80 frames with one easy Car each, detected exactly with scores 1 - i/200 (descending by frame).
std::vector<data::FrameAnnotations> car_frames(int n = 80) {
  std::vector<data::FrameAnnotations> frames;
  for (int i = 0; i < n; ++i)
    frames.push_back({frame_name(i), {gt_object("Car", -10, 20, {100, 100, 200, 150})}});
  return frames;
}

eval::Predictions car_detections(const std::vector<data::FrameAnnotations>& gt) {
  eval::Predictions pred;
  for (size_t i = 0; i < gt.size(); ++i)
    pred[gt[i].frame_id].push_back(detection(gt[i].objects[0], 1.0 - i / 200.0));
  return pred;
}

eval::EvalOptions car_only() {
  eval::EvalOptions o;
  o.classes = {"Car"};
  return o;
}

void expect_all(const eval::ClassResult& r, double r40, double r11, const std::string& what,
                std::vector<int> metrics = {0, 1, 2, 3}, std::vector<int> diffs = {0, 1, 2}) {
  for (int m : metrics) {
    for (int d : diffs) {
      EXPECT_NEAR(r.ap_r40[m][d], r40, kTol) << what << " " << r.cls << " " << eval::metric_name(m)
                                             << " " << eval::difficulty_name(d) << " R40";
      EXPECT_NEAR(r.ap_r11[m][d], r11, kTol) << what << " " << r.cls << " " << eval::metric_name(m)
                                             << " " << eval::difficulty_name(d) << " R11";
    }
  }
}

TEST(KittiEval, PerfectPredictionsGive100Everywhere) {
  // 80 valid GTs per class: the 41 thresholds cover recall 1/80, 2/80, 4/80, ..., 80/80, so every
  // precision slot is 1. (With 40 GTs the sampling would leave slot 40 empty: 97.5.)
  const auto gt = three_class_frames(80);
  const auto r = eval::evaluate_kitti(gt, perfect_predictions(gt));
  ASSERT_EQ(r.results.size(), 6u);
  for (const auto& c : r.results) {
    expect_all(c, 100.0, 100.0, "perfect");
    EXPECT_EQ(c.num_gt, (std::array<int64_t, 3>{80, 80, 80}));
    EXPECT_EQ(c.curves[kMetricBbox][1].thresholds.size(), 41u);
  }
  for (int s = 0; s < 2; ++s)
    for (int m = 0; m < 4; ++m)
      for (int d = 0; d < 3; ++d) EXPECT_NEAR(r.mean_r40[s][m][d], 100.0, kTol);
}

TEST(KittiEval, NoPredictionsGiveZero) {
  const auto gt = three_class_frames(10);
  const auto r = eval::evaluate_kitti(gt, {});
  for (const auto& c : r.results) {
    expect_all(c, 0.0, 0.0, "none");
    EXPECT_EQ(c.num_gt[0], 10);
    EXPECT_TRUE(c.curves[kMetric3d][2].thresholds.empty());
  }
}

TEST(KittiEval, OneTpOneFpSingleGt) {
  // One GT, a TP and a far-away FP. A single TP score gives a single threshold: precision slot 0
  // only (recall 1 sits in slot 0), so R40 (slots 1..40) is 0 and R11 = p0 / 11.
  const std::vector<data::FrameAnnotations> gt{
      {"a", {gt_object("Car", -10, 20, {100, 100, 200, 150})}}};
  const auto far_fp = gt_object("Car", 15, 40, {900, 100, 960, 160});
  for (const bool tp_first : {true, false}) {
    eval::Predictions pred;
    pred["a"] = {detection(gt[0].objects[0], tp_first ? 0.9 : 0.5),
                 detection(far_fp, tp_first ? 0.5 : 0.9)};
    const auto r = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
    const auto& curve = r.curves[kMetricBbox][0];
    ASSERT_EQ(curve.thresholds.size(), 1u);
    EXPECT_DOUBLE_EQ(curve.thresholds[0], tp_first ? 0.9 : 0.5);
    EXPECT_EQ(curve.tp[0], 1);
    EXPECT_EQ(curve.fp[0], tp_first ? 0 : 1);  // the FP only counts when it scores above the TP
    EXPECT_EQ(curve.fn[0], 0);
    const double p0 = tp_first ? 1.0 : 0.5;
    EXPECT_DOUBLE_EQ(curve.precision[0], p0);
    for (int k = 1; k < eval::kNumSamplePts; ++k) EXPECT_EQ(curve.precision[k], 0.0);
    expect_all(r, 0.0, 100.0 * p0 / 11.0, tp_first ? "TP first" : "FP first");
  }
}

TEST(KittiEval, OneFpAmong80TpsGivesTheHandCurve) {
  // 80 GTs, TP scores 1 - i/200, one FP scored 0.8025: between TP #40 (0.805) and #41 (0.8).
  // Thresholds: TP indices 0, 1, 3, 5, ..., 79 (slot k >= 1 holds TP index 2k - 1, TP = 2k).
  // The FP counts from TP index 40 on, i.e. slots k >= 21: precision 2k / (2k + 1), whose running
  // maximum from the right is 80/81; slots 0..20 have precision 1.
  auto gt = car_frames();
  auto pred = car_detections(gt);
  pred[gt[5].frame_id].push_back(detection(gt_object("Car", 15, 40, {900, 100, 960, 160}), 0.8025));
  const auto r = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
  for (int m = 0; m < 4; ++m) {
    const auto& c = r.curves[m][0];
    ASSERT_EQ(c.thresholds.size(), 41u);
    for (int k = 0; k < 41; ++k) {
      EXPECT_EQ(c.tp[k], k == 0 ? 1 : 2 * k) << k;
      EXPECT_EQ(c.fp[k], k >= 21 ? 1 : 0) << k;
      EXPECT_EQ(c.fn[k], 80 - c.tp[k]) << k;
      EXPECT_NEAR(c.precision[k], k <= 20 ? 1.0 : 80.0 / 81.0, kTol) << k;
    }
  }
  expect_all(r, 100.0 * (20 + 20 * 80.0 / 81.0) / 40.0, 100.0 * (6 + 5 * 80.0 / 81.0) / 11.0,
             "80 TP + 1 FP");
}

TEST(KittiEval, OverlapExactlyAtTheThresholdIsNotATp) {
  // 2-D: [100,100,200,170] in [100,100,200,200]: IoU = 7000 / 10000 = 0.7 exactly.
  // BEV / 3-D: a 2 x 2 x 2 box centred in a 4 x 2 x 2 one: IoU = 4 / 8 = 8 / 16 = 0.5 exactly,
  // the loose Car threshold.
  for (const double extra : {0.0, 0.02}) {
    std::vector<data::FrameAnnotations> gt;
    eval::Predictions pred;
    for (int i = 0; i < 80; ++i) {
      const auto g = gt_object("Car", -10, 20, {100, 100, 200, 200}, 4.0, 2.0, 2.0);
      auto d = gt_object("Car", -10, 20, {100, 100, 200, 170 + 50 * extra}, 2.0 + extra, 2.0, 2.0);
      gt.push_back({frame_name(i), {g}});
      pred[frame_name(i)] = {detection(d, 0.5 + i * 0.001)};
    }
    const auto ov = eval::compute_frame_overlaps(gt[0].objects, pred[frame_name(0)]);
    if (extra == 0.0) {
      ASSERT_EQ(ov.at(kMetricBbox, 0, 0), 0.7);
      ASSERT_EQ(ov.at(kMetricBev, 0, 0), 0.5);
      ASSERT_EQ(ov.at(kMetric3d, 0, 0), 0.5);
    } else {
      ASSERT_GT(ov.at(kMetricBbox, 0, 0), 0.7);
      ASSERT_GT(ov.at(kMetricBev, 0, 0), 0.5);
      ASSERT_GT(ov.at(kMetric3d, 0, 0), 0.5);
    }
    const auto res = eval::evaluate_kitti(gt, pred, car_only());
    const double expected = extra == 0.0 ? 0.0 : 100.0;
    expect_all(res.get("Car", kStrict), expected, expected, "bbox at 0.7",
               {kMetricBbox, kMetricAos});
    expect_all(res.get("Car", kLoose), expected, expected, "bev/3d at 0.5",
               {kMetricBev, kMetric3d});
  }
}

TEST(KittiEval, VanDetectedAsCarIsNeitherTpNorFp) {
  // A Car detection on a Van with the top score: ignored, so Car AP stays 100 and #GT 80. The same
  // detection on a Truck (not a neighbour class) is an FP above every threshold: precision
  // TP / (TP + 1), whose running maximum is 80/81 in every slot.
  for (const char* other : {"Van", "Truck"}) {
    auto gt = car_frames();
    auto pred = car_detections(gt);
    const auto van = gt_object(other, 10, 30, {600, 100, 700, 160});
    gt[3].objects.push_back(van);
    auto as_car = van;
    as_car.type = "Car";
    pred[gt[3].frame_id].push_back(detection(as_car, 1.5));  // above every TP score (<= 1)
    const auto r = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
    EXPECT_EQ(r.num_gt[1], 80);
    const double expected = std::string(other) == "Van" ? 100.0 : 100.0 * 80.0 / 81.0;
    expect_all(r, expected, expected, other);
  }
}

TEST(KittiEval, GtTooSmallForEasyCountsForModerateOnly) {
  // A 30 px high car: too small for Easy (<= 40), fine for Moderate/Hard (> 25).
  for (const bool detected : {true, false}) {
    auto gt = car_frames();
    auto pred = car_detections(gt);
    const auto small = gt_object("Car", 10, 30, {600, 100, 650, 130});
    gt[7].objects.push_back(small);
    if (detected) pred[gt[7].frame_id].push_back(detection(small, 0.95));
    const auto r = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
    EXPECT_EQ(r.num_gt, (std::array<int64_t, 3>{80, 81, 81}));
    // Easy: the GT and the (equally small) detection are ignored, nothing changes.
    expect_all(r, 100.0, 100.0, "easy", {0, 1, 2, 3}, {0});
    if (detected) expect_all(r, 100.0, 100.0, "moderate/hard", {0, 1, 2, 3}, {1, 2});
    // At the lowest threshold: Easy sees 80 TPs of 80, Moderate 81 (or 80 and one FN) of 81.
    for (int m = 0; m < 3; ++m) {
      EXPECT_EQ(r.curves[m][0].tp.back(), 80);
      EXPECT_EQ(r.curves[m][0].fn.back(), 0);
      EXPECT_EQ(r.curves[m][1].tp.back(), detected ? 81 : 80);
      EXPECT_EQ(r.curves[m][1].fn.back(), detected ? 0 : 1);
    }
  }
  // The limit itself: a box exactly 40 px high is too small for Easy (official `<=`), and kept
  // with prclibo's `<`.
  const auto at_limit = gt_object("Car", 0, 20, {0, 0, 10, 40});
  EXPECT_EQ(eval::ground_truth_label(at_limit, "Car", 0), eval::kIgnored);
  EXPECT_EQ(eval::ground_truth_label(at_limit, "Car", 0, false), eval::kValid);
  EXPECT_EQ(eval::ground_truth_label(at_limit, "Car", 1), eval::kValid);
}

TEST(KittiEval, DontCareAbsorbs2dFalsePositivesButNotBevOr3d) {
  // A top-scored Car detection inside a DontCare region and far from every car in 3-D:
  // bbox/AOS ignore it (100), BEV/3-D count it as an FP at every threshold (80/81).
  auto gt = car_frames();
  auto pred = car_detections(gt);
  gt[0].objects.push_back(dontcare({600, 50, 900, 300}));
  const auto fp = gt_object("Car", 15, 30, {650, 100, 750, 200});
  pred[gt[0].frame_id].push_back(detection(fp, 1.5));  // above every TP score (<= 1)
  const auto r = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
  expect_all(r, 100.0, 100.0, "2-D", {kMetricBbox, kMetricAos});
  expect_all(r, 100.0 * 80 / 81, 100.0 * 80 / 81, "BEV/3-D", {kMetricBev, kMetric3d});
}

TEST(KittiEval, DetectionsBelowTheHeightLimitAreIgnored) {
  // A 20 px detection (< 25) is ignored at every difficulty; a 30 px one only at Easy (< 40) and
  // is a top-scored FP for Moderate/Hard.
  for (const double height : {20.0, 30.0}) {
    auto gt = car_frames();
    auto pred = car_detections(gt);
    pred[gt[0].frame_id].push_back(
        detection(gt_object("Car", 15, 30, {650, 100, 750, 100 + height}), 1.5));
    const auto r = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
    expect_all(r, 100.0, 100.0, "easy", {0, 1, 2, 3}, {0});
    const double expected = height < 25 ? 100.0 : 100.0 * 80 / 81;
    expect_all(r, expected, expected, "moderate/hard", {0, 1, 2, 3}, {1, 2});
  }
}

TEST(KittiEval, AnIgnoredDetectionOnAValidGtConsumesItWithoutTpOrFn) {
  // Frame 4's detection keeps its 3-D box but is only 20 px high in the image: ignored at every
  // difficulty. In BEV/3-D its GT then finds only that ignored candidate, so it is neither TP nor
  // FN; in 2-D the shrunk box overlaps 0.4 < 0.7, so the GT is an FN there.
  auto gt = car_frames();
  auto pred = car_detections(gt);
  pred[gt[4].frame_id][0].bbox = {100, 100, 200, 120};
  const auto r = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
  for (int m = 0; m < 3; ++m)
    for (int d = 0; d < 3; ++d) {
      EXPECT_EQ(r.curves[m][d].tp.back(), 79);
      EXPECT_EQ(r.curves[m][d].fn.back(), m == kMetricBbox ? 1 : 0);
      EXPECT_EQ(r.curves[m][d].fp.back(), 0);
    }
}

TEST(KittiEval, ObjectLabelsFollowCleanData) {
  const auto ped = gt_object("Pedestrian", 0, 10, {0, 0, 20, 100});
  auto sitting = ped;
  sitting.type = "Person_sitting";
  auto cyclist = ped;
  cyclist.type = "Cyclist";
  EXPECT_EQ(eval::ground_truth_label(ped, "Pedestrian", 0), eval::kValid);
  EXPECT_EQ(eval::ground_truth_label(sitting, "Pedestrian", 0), eval::kIgnored);
  EXPECT_EQ(eval::ground_truth_label(sitting, "Cyclist", 0), eval::kNotConsidered);
  EXPECT_EQ(eval::ground_truth_label(ped, "Cyclist", 0), eval::kNotConsidered);  // no neighbour
  auto occluded = ped;
  occluded.occluded = 1;
  EXPECT_EQ(eval::ground_truth_label(occluded, "Pedestrian", 0), eval::kIgnored);
  EXPECT_EQ(eval::ground_truth_label(occluded, "Pedestrian", 1), eval::kValid);
  auto truncated = ped;
  truncated.truncated = 0.4;
  EXPECT_EQ(eval::ground_truth_label(truncated, "Pedestrian", 1), eval::kIgnored);
  EXPECT_EQ(eval::ground_truth_label(truncated, "Pedestrian", 2), eval::kValid);
  // Detections: the height test first, so a small detection of another class is ignored (1).
  auto small_cyclist = detection(cyclist, 0.5);
  small_cyclist.bbox = {0, 0, 20, 24};
  EXPECT_EQ(eval::detection_label(small_cyclist, "Pedestrian", 1), eval::kIgnored);
  EXPECT_EQ(eval::detection_label(detection(cyclist, 0.5), "Pedestrian", 1), eval::kNotConsidered);
  EXPECT_EQ(eval::detection_label(detection(ped, 0.5), "pedestrian", 1), eval::kValid);
}

TEST(KittiEval, ClassesAreMatchedCaseInsensitivelyAndMeanIsOverClasses) {
  // Car and Cyclist detected perfectly, Pedestrian missed: mean = (100 + 0 + 100) / 3.
  const auto gt = three_class_frames(80);
  auto pred = perfect_predictions(gt);
  for (auto& [id, dets] : pred) {
    std::vector<data::KittiObject> kept;
    for (auto d : dets) {
      if (d.type == "Pedestrian") continue;
      if (d.type == "Car") d.type = "car";
      kept.push_back(d);
    }
    dets = kept;
  }
  const auto r = eval::evaluate_kitti(gt, pred);
  expect_all(r.get("Car"), 100, 100, "car");
  expect_all(r.get("Pedestrian"), 0, 0, "ped");
  for (int m = 0; m < 4; ++m)
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(r.mean_r40[kStrict][m][d], 200.0 / 3.0, kTol);
}

TEST(KittiEval, ConfiguredClassUsesItsOverlaps) {
  std::vector<data::FrameAnnotations> gt;
  for (int i = 0; i < 80; ++i)
    gt.push_back({frame_name(i), {gt_object("Tram", 0, 30, {300, 100, 500, 200}, 15, 3.5, 2.6)}});
  auto pred = perfect_predictions(gt);
  eval::EvalOptions o;
  o.classes = {"Tram"};
  STAL3D_EXPECT_THROWS_WITH(eval::evaluate_kitti(gt, pred, o),
                            "no default minimum overlaps for class 'Tram'");
  o.min_overlaps["Tram"] = {{0.7, 0.7, 0.7}, {0.5, 0.5, 0.5}};
  const auto r = eval::evaluate_kitti(gt, pred, o);
  expect_all(r.get("Tram"), 100, 100, "tram");
  EXPECT_EQ(r.get("Tram", kLoose).min_overlap[1], 0.5);
}

TEST(KittiEval, MissingPredictionFrameMeansNoDetectionsAndUnknownFrameIsAnError) {
  auto gt = car_frames();
  auto pred = car_detections(gt);
  auto with_empty = pred;
  pred.erase(gt[10].frame_id);
  with_empty[gt[10].frame_id].clear();
  const auto a = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
  const auto b = eval::evaluate_kitti(gt, with_empty, car_only()).get("Car");
  for (int m = 0; m < 4; ++m)
    for (int d = 0; d < 3; ++d) {
      EXPECT_EQ(a.ap_r40[m][d], b.ap_r40[m][d]);
      if (m < 3) {
        EXPECT_EQ(a.curves[m][d].fn.back(), 1);  // the frame's car is missed
      }
    }
  pred["999999"] = {};
  STAL3D_EXPECT_THROWS_WITH(eval::evaluate_kitti(gt, pred, car_only()),
                            "predictions for frame '999999', which is not in the ground truth");
  auto twice = gt;
  twice.push_back(gt[0]);
  STAL3D_EXPECT_THROWS_WITH(eval::evaluate_kitti(twice, {}, car_only()), "listed twice");
}

TEST(KittiEval, RecallThresholdsAndApFormulas) {
  // 2 GTs, TP scores {0.7, 0.9}: both kept (the first always, the last always).
  EXPECT_EQ(eval::recall_thresholds({0.7, 0.9}, 2), (std::vector<double>{0.9, 0.7}));
  // 1000 GTs all found: 41 thresholds, the first the top score, the last the lowest.
  std::vector<double> s;
  for (int i = 0; i < 1000; ++i) s.push_back(i / 1000.0);
  const auto t = eval::recall_thresholds(s, 1000);
  ASSERT_EQ(t.size(), 41u);
  EXPECT_EQ(t.front(), 0.999);
  EXPECT_EQ(t.back(), 0.0);
  // Target recall k/40 = 25k/1000 lands on index 25k - 1, i.e. score 1 - 25k/1000.
  for (int k = 1; k < 41; ++k) EXPECT_NEAR(t[k], 1.0 - 25.0 * k / 1000.0, 1e-12) << k;
  std::array<double, 41> p{};
  p[0] = 1.0;  // R40 skips recall 0
  EXPECT_EQ(eval::ap_r40(p), 0.0);
  EXPECT_NEAR(eval::ap_r11(p), 100.0 / 11.0, kTol);
  p.fill(0.5);
  EXPECT_NEAR(eval::ap_r40(p), 50.0, kTol);
  EXPECT_NEAR(eval::ap_r11(p), 50.0, kTol);
}

TEST(KittiEval, OrientationSimilarityUsesAlphaDifference) {
  // Every detection's alpha off by pi/2: similarity (1 + cos(pi/2)) / 2 = 1/2 per TP, so AOS is
  // half the bbox AP (precision 1 everywhere).
  auto gt = car_frames();
  auto pred = car_detections(gt);
  for (auto& [id, d] : pred) d[0].alpha += M_PI / 2;
  const auto r = eval::evaluate_kitti(gt, pred, car_only()).get("Car");
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(r.ap_r40[kMetricBbox][d], 100.0, kTol);
    EXPECT_NEAR(r.ap_r40[kMetricAos][d], 50.0, kTol);
    EXPECT_NEAR(r.ap_r11[kMetricAos][d], 50.0, kTol);
  }
}

}  // namespace
}  // namespace stal3d::test
