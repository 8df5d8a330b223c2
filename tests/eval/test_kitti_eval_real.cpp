// The evaluator against a peer: 100 real KITTI val frames with a real detector's Car detections and
// the numbers the public C++ evaluators print for them (kitti_eval_sample/expected), plus the real
// kitti_object frames with perturbed label copies whose IoUs follow from geometry.
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "eval_test_utils.h"
#include "stal3d/eval/difficulty.h"
#include "stal3d/eval/eval_io.h"
#include "stal3d/eval/kitti_eval.h"
#include "stal3d/eval/overlaps.h"
#include "support.h"

namespace stal3d::test {
namespace {

using eval::kMetric3d;
using eval::kMetricAos;
using eval::kMetricBbox;
using eval::kMetricBev;

std::string sample(const std::string& rel) { return real_data("kitti_eval_sample/" + rel); }

// "key : a b c" or "key AP: a b c" lines of the oracles' stdout.
std::array<double, 3> oracle_line(const std::string& file, const std::string& key) {
  std::ifstream in(file);
  EXPECT_TRUE(in.good()) << file;
  for (std::string line; std::getline(in, line);) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string head = line.substr(0, colon);
    while (!head.empty() && head.back() == ' ') head.pop_back();
    if (head != key) continue;
    std::istringstream v(line.substr(colon + 1));
    std::array<double, 3> out{};
    v >> out[0] >> out[1] >> out[2];
    return out;
  }
  ADD_FAILURE() << "no line '" << key << "' in " << file;
  return {};
}

std::vector<std::vector<double>> number_rows(const std::string& file) {
  std::ifstream in(file);
  EXPECT_TRUE(in.good()) << file;
  std::vector<std::vector<double>> rows;
  for (std::string line; std::getline(in, line);) {
    std::istringstream v(line);
    std::vector<double> row;
    for (double x; v >> x;) row.push_back(x);
    if (!row.empty()) rows.push_back(row);
  }
  return rows;
}

eval::EvalResult evaluate_sample(bool official_height = true) {
  const auto ids = data::read_frame_ids(sample("frame_ids.txt"));
  EXPECT_EQ(ids.size(), 100u);
  const auto gt = eval::load_ground_truth(eval::resolve_label_dir(sample("gt")), ids);
  const auto pred = eval::load_predictions(sample("det/data"));
  eval::EvalOptions o;
  o.classes = {"Car"};
  o.gt_min_height_inclusive = official_height;
  return eval::evaluate_kitti(gt, pred, o);
}

TEST(KittiEvalSample, ReproducesTheOfficialR40Numbers) {
  STAL3D_REQUIRE_REAL_DATA("kitti_eval_sample");
  const auto r = evaluate_sample().get("Car");
  const std::string out = sample("expected/r40_kitti_native_evaluation_stdout.txt");
  const std::pair<int, const char*> rows[] = {{kMetricBbox, "car_detection_AP"},
                                              {kMetricAos, "car_orientation_AOS"},
                                              {kMetricBev, "car_detection_BEV_AP"},
                                              {kMetric3d, "car_detection_3D_AP"}};
  for (const auto& [metric, key] : rows) {
    const auto expected = oracle_line(out, key);
    for (int d = 0; d < 3; ++d)
      EXPECT_NEAR(r.ap_r40[metric][d], expected[d], 1e-4) << key << " " << eval::difficulty_name(d);
  }
  // The README's table, as a guard against a misread file.
  EXPECT_NEAR(r.ap_r40[kMetric3d][1], 73.972305, 1e-4);
  EXPECT_NEAR(r.ap_r40[kMetricBev][1], 87.043129, 1e-4);
}

TEST(KittiEvalSample, ReproducesTheR11NumbersUpToTheHeightQuirk) {
  STAL3D_REQUIRE_REAL_DATA("kitti_eval_sample");
  // prclibo/kitti_eval drops a GT only when its height is < the limit (official: <=). Here the only
  // GT at exactly a limit (000039, Car, 40.00 px) is occluded, hence outside Easy anyway: both
  // rules must give the oracle's numbers.
  const std::string out = sample("expected/r11_prclibo_stdout.txt");
  const std::pair<int, const char*> rows[] = {{kMetricBbox, "car_detection AP"},
                                              {kMetricAos, "car_orientation AP"},
                                              {kMetricBev, "car_detection_ground AP"},
                                              {kMetric3d, "car_detection_3d AP"}};
  for (const bool official : {true, false}) {
    const auto r = evaluate_sample(official).get("Car");
    for (const auto& [metric, key] : rows) {
      const auto expected = oracle_line(out, key);
      for (int d = 0; d < 3; ++d)
        EXPECT_NEAR(r.ap_r11[metric][d], expected[d], 1e-4)
            << key << " " << eval::difficulty_name(d) << (official ? " official" : " quirk");
    }
  }
}

TEST(KittiEvalSample, PrecisionCurvesMatchTheOraclesFiles) {
  STAL3D_REQUIRE_REAL_DATA("kitti_eval_sample");
  // The oracles print the 41 interpolated precisions with 6 decimals.
  const auto r = evaluate_sample().get("Car");
  const std::string dir = sample("expected/r40_kitti_native_evaluation_precision/");
  const auto check = [&](int metric, const std::vector<std::vector<double>>& by_difficulty,
                         const std::string& what) {
    ASSERT_EQ(by_difficulty.size(), 3u) << what;
    for (int d = 0; d < 3; ++d) {
      ASSERT_EQ(by_difficulty[d].size(), 41u) << what;
      for (int k = 0; k < 41; ++k)
        EXPECT_NEAR(r.curves[metric][d].precision[k], by_difficulty[d][k], 1e-6)
            << what << " " << eval::difficulty_name(d) << " slot " << k;
    }
  };
  check(kMetricBbox, number_rows(dir + "stats_car_detection.txt"), "bbox");
  check(kMetricAos, number_rows(dir + "stats_car_orientation.txt"), "aos");
  // BEV and 3-D files: rows (recall, easy, moderate, hard).
  for (const auto& [metric, file] :
       {std::pair<int, const char*>{kMetricBev, "car_detection_BEV_AP.txt"},
        {kMetric3d, "car_detection_3D_AP.txt"}}) {
    const auto rows = number_rows(dir + file);
    ASSERT_EQ(rows.size(), 41u);
    std::vector<std::vector<double>> t(3, std::vector<double>(41));
    for (int k = 0; k < 41; ++k) {
      EXPECT_NEAR(rows[k][0], k / 40.0, 1e-6);
      for (int d = 0; d < 3; ++d) t[d][k] = rows[k][d + 1];
    }
    check(metric, t, file);
  }
}

TEST(KittiEvalSample, InvariantToFrameNamesFrameOrderAndDetectionOrder) {
  STAL3D_REQUIRE_REAL_DATA("kitti_eval_sample");
  const auto ids = data::read_frame_ids(sample("frame_ids.txt"));
  const auto gt = eval::load_ground_truth(sample("gt/label_2"), ids);
  const auto pred = eval::load_predictions(sample("det/data"));
  eval::EvalOptions o;
  o.classes = {"Car", "Pedestrian"};
  const auto ref = eval::evaluate_kitti(gt, pred, o);

  std::vector<data::FrameAnnotations> gt2;
  eval::Predictions pred2;
  for (int i = static_cast<int>(gt.size()) - 1; i >= 0; --i) {
    const std::string name = "renamed_" + std::to_string(1000 - i);
    gt2.push_back({name, gt[i].objects});
    auto it = pred.find(gt[i].frame_id);
    if (it == pred.end()) continue;
    auto dets = it->second;
    std::reverse(dets.begin(), dets.end());
    pred2[name] = dets;
  }
  const auto moved = eval::evaluate_kitti(gt2, pred2, o);
  ASSERT_EQ(ref.results.size(), moved.results.size());
  for (size_t c = 0; c < ref.results.size(); ++c)
    for (int m = 0; m < 4; ++m)
      for (int d = 0; d < 3; ++d) {
        EXPECT_NEAR(ref.results[c].ap_r40[m][d], moved.results[c].ap_r40[m][d], 1e-9);
        EXPECT_NEAR(ref.results[c].ap_r11[m][d], moved.results[c].ap_r11[m][d], 1e-9);
      }
  EXPECT_GT(ref.get("Car").ap_r40[kMetric3d][1], 50.0);
}

TEST(KittiEvalSample, SameNumbersOnTwoThreads) {
  STAL3D_REQUIRE_REAL_DATA("kitti_eval_sample");
  const auto one = evaluate_sample();
  at::set_num_threads(2);
  const auto two = evaluate_sample();
  at::set_num_threads(1);
  for (int m = 0; m < 4; ++m)
    for (int d = 0; d < 3; ++d) {
      EXPECT_EQ(one.get("Car").ap_r40[m][d], two.get("Car").ap_r40[m][d]);
      EXPECT_EQ(one.get("Car", eval::kLoose).ap_r11[m][d],
                two.get("Car", eval::kLoose).ap_r11[m][d]);
    }
}

TEST(KittiEvalSample, BevApIsAtLeast3dAp) {
  STAL3D_REQUIRE_REAL_DATA("kitti_eval_sample");
  const auto r = evaluate_sample();
  for (const auto& c : r.results)
    for (int d = 0; d < 3; ++d) {
      EXPECT_GE(c.ap_r40[kMetricBev][d], c.ap_r40[kMetric3d][d]) << c.cls << " " << d;
      EXPECT_GE(c.ap_r11[kMetricBev][d], c.ap_r11[kMetric3d][d]) << c.cls << " " << d;
    }
}

// Real labels of kitti_object; each object copied as a detection shifted by `frac` of its length
// along its own length axis. For a rectangle and its copy moved by d along one side of length l,
// BEV IoU = (l - d) w / (2 l w - (l - d) w) = (l - d) / (l + d); the heights coincide, so the
// 3-D IoU is the same.
struct Perturbed {
  std::vector<data::FrameAnnotations> gt;
  eval::Predictions pred;
};

Perturbed perturbed_kitti_object(double frac) {
  Perturbed p;
  int k = 0;
  for (const char* id : {"000000", "000001", "000002"}) {
    const auto objects =
        data::load_kitti_objects(real_data("kitti_object/training/label_2/") + id + ".txt");
    p.gt.push_back({id, objects});
    auto& dets = p.pred[id];
    for (const auto& o : objects) {
      if (o.type == "DontCare") continue;
      auto d = detection(o, 0.9 - 0.1 * k++);
      const double shift = frac * o.l;
      d.x += shift * std::cos(o.ry);
      d.z -= shift * std::sin(o.ry);
      dets.push_back(d);
    }
  }
  return p;
}

TEST(KittiEvalReal, PerturbedLabelsGiveTheGeometricIous) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  for (const double frac : {0.05, 0.1, 0.2, 0.4}) {
    const auto p = perturbed_kitti_object(frac);
    const double expected = (1 - frac) / (1 + frac);
    for (const auto& f : p.gt) {
      const auto& dets = p.pred.at(f.frame_id);
      const auto ov = eval::compute_frame_overlaps(f.objects, dets);
      int di = 0;
      for (size_t g = 0; g < f.objects.size(); ++g) {
        if (f.objects[g].type == "DontCare") continue;
        EXPECT_NEAR(ov.at(kMetricBev, di, static_cast<int>(g)), expected, 1e-9)
            << f.frame_id << " " << g;
        EXPECT_NEAR(ov.at(kMetric3d, di, static_cast<int>(g)), expected, 1e-9)
            << f.frame_id << " " << g;
        EXPECT_EQ(ov.at(kMetricBbox, di, static_cast<int>(g)), 1.0);
        ++di;
      }
    }
  }
}

TEST(KittiEvalReal, PerturbedLabelsMatchOnlyAboveTheClassThreshold) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  // Valid GTs: one Car (000002, 33 px high: Moderate/Hard; the 000001 Car is 21.6 px, too small)
  // and one Pedestrian (000000, Easy); the Cyclist (000001) is occluded 3, in no difficulty. A
  // single GT with a single TP gives precision 1 in slot 0 only: R11 = 100/11, R40 = 0; a miss
  // gives 0. Shift 0.1 l -> IoU 0.818; 0.2 l -> 0.667.
  for (const double frac : {0.1, 0.2}) {
    const auto p = perturbed_kitti_object(frac);
    const auto r = eval::evaluate_kitti(p.gt, p.pred);
    const double iou = (1 - frac) / (1 + frac);
    const auto& car = r.get("Car", eval::kStrict);
    const auto& car_loose = r.get("Car", eval::kLoose);
    const auto& ped = r.get("Pedestrian", eval::kStrict);
    EXPECT_EQ(car.num_gt, (std::array<int64_t, 3>{0, 1, 1}));
    EXPECT_EQ(ped.num_gt, (std::array<int64_t, 3>{1, 1, 1}));
    EXPECT_EQ(r.get("Cyclist").num_gt, (std::array<int64_t, 3>{0, 0, 0}));
    for (int d = 1; d < 3; ++d) {
      EXPECT_NEAR(car.ap_r11[kMetricBbox][d], 100.0 / 11, 1e-9);
      EXPECT_NEAR(car.ap_r11[kMetricBev][d], iou > 0.7 ? 100.0 / 11 : 0.0, 1e-9) << frac;
      EXPECT_NEAR(car.ap_r11[kMetric3d][d], iou > 0.7 ? 100.0 / 11 : 0.0, 1e-9) << frac;
      EXPECT_NEAR(car_loose.ap_r11[kMetric3d][d], 100.0 / 11, 1e-9) << frac;  // 0.667 > 0.5
      EXPECT_EQ(car.ap_r40[kMetric3d][d], 0.0);
    }
    EXPECT_EQ(car.ap_r11[kMetricBbox][0], 0.0);  // no Easy car
    for (int d = 0; d < 3; ++d)
      EXPECT_NEAR(ped.ap_r11[kMetric3d][d], iou > 0.5 ? 100.0 / 11 : 0.0, 1e-9);
  }
}

}  // namespace
}  // namespace stal3d::test
