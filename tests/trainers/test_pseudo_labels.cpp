// Pseudo-label thresholds, the round files and the pseudo-label quality measure.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "pseudo_label_test_utils.h"
#include "stal3d/trainers/pseudo_label/quality.h"
#include "stal3d/trainers/pseudo_label/round_file.h"
#include "stal3d/trainers/pseudo_label/thresholds.h"
#include "support.h"

namespace stal3d::test {
namespace {

namespace fs = std::filesystem;
using trainers::PseudoBoxes;
using trainers::PseudoLabelMap;
using trainers::PseudoLabelThresholds;

std::vector<int64_t> ints(const at::Tensor& t) {
  const at::Tensor c = t.to(at::kLong).contiguous();
  return {c.data_ptr<int64_t>(), c.data_ptr<int64_t>() + c.numel()};
}

nn::FramePredictions predictions(const std::vector<float>& scores, const std::vector<int64_t>& labels) {
  const int64_t n = static_cast<int64_t>(scores.size());
  nn::FramePredictions p;
  p.boxes = at::arange(n * 7, at::kFloat).view({n, 7});
  p.scores = at::tensor(scores, at::kFloat);
  p.labels = at::tensor(labels, at::kLong);
  p.cls_scores = p.scores * 0.5;
  p.iou_scores = p.scores * 0.25;
  return p;
}

std::string temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("stal3d_trainer_tests_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

// Candidates with positive classes, as a round's predict() hands them over.
PseudoBoxes candidates(const std::vector<float>& scores, const std::vector<int64_t>& labels) {
  PseudoLabelThresholds everything;
  everything.pos = {0.0};
  everything.neg = {0.0};
  return trainers::select_pseudo_labels(predictions(scores, labels), everything);
}

TEST(PseudoLabelThresholds, QuantilesOfTheRoundsCandidatesPerClass) {
  // Class 1: 0.1 .. 0.5 over two frames; class 2: none; class 3: one box.
  PseudoLabelMap c;
  c["a"] = candidates({0.5f, 0.1f, 0.9f}, {1, 1, 3});
  c["b"] = candidates({0.3f, 0.2f, 0.4f}, {1, 1, 1});
  c["empty"] = PseudoBoxes::make_empty();
  PseudoLabelThresholds fallback;
  fallback.pos = {0.6, 0.55, 0.55};
  fallback.neg = {0.2, 0.15, 0.2};
  const PseudoLabelThresholds t = trainers::quantile_thresholds(c, {0.7}, {0.3}, 3, fallback);
  ASSERT_EQ(t.pos.size(), 3u);
  // Sorted 0.1 0.2 0.3 0.4 0.5: position 0.7 * 4 = 2.8 -> 0.3 + 0.8 * 0.1; 0.3 * 4 = 1.2 -> 0.2 + 0.2 * 0.1.
  EXPECT_NEAR(t.pos[0], 0.38, 1e-6);
  EXPECT_NEAR(t.neg[0], 0.22, 1e-6);
  EXPECT_DOUBLE_EQ(t.pos[1], 0.55) << "no candidates: the fixed value";
  EXPECT_DOUBLE_EQ(t.neg[1], 0.15);
  EXPECT_NEAR(t.pos[2], 0.9, 1e-6);
  EXPECT_NEAR(t.neg[2], 0.9, 1e-6);
  // Per-class quantiles: class 3 keeps everything.
  const PseudoLabelThresholds u = trainers::quantile_thresholds(c, {0.7, 0.5, 0.0}, {0.3, 0.0, 0.0}, 3, fallback);
  EXPECT_NEAR(u.pos[2], 0.9, 1e-6);
  STAL3D_EXPECT_THROWS_WITH(trainers::quantile_thresholds(c, {0.7}, {0.3}, 2, fallback), "has class 3 beyond 1..2");
  STAL3D_EXPECT_THROWS_WITH(trainers::quantile_thresholds(c, {0.2}, {0.3}, 3, fallback), "neg 0.3 above pos 0.2");

  // The bands applied to candidates: < neg dropped, [neg, pos) ignored, >= pos positive.
  const PseudoBoxes b = trainers::apply_thresholds(c["b"], t);
  EXPECT_EQ(ints(b.classes), (std::vector<int64_t>{-1, 1})) << "0.2 dropped, 0.3 ignored, 0.4 positive";
  EXPECT_TRUE(at::allclose(b.scores, at::tensor({0.3f, 0.4f})));
  EXPECT_EQ(ints(b.counters), (std::vector<int64_t>{0, 0}));
  EXPECT_TRUE(trainers::apply_thresholds(PseudoBoxes::make_empty(), t).empty());
  PseudoBoxes ignored = c["a"];
  ignored.classes = -ignored.classes;
  STAL3D_EXPECT_THROWS_WITH(trainers::apply_thresholds(ignored, t), "candidates must have positive classes");
}

TEST(PseudoLabelRoundFile, RecordsItsThresholds) {
  const std::string dir = temp_dir("round_thresholds");
  PseudoLabelMap labels;
  labels["000001"] = candidates({0.7f, 0.3f}, {1, 2});
  PseudoLabelThresholds t;
  t.pos = {0.61, 0.5};
  t.neg = {0.2, 0.25};
  trainers::write_round_file(dir + "/round_0.json", 0, labels, &t);
  const trainers::RoundFile f = trainers::read_round_file(dir + "/round_0.json");
  ASSERT_TRUE(f.thresholds.has_value());
  EXPECT_EQ(f.thresholds->pos, t.pos);
  EXPECT_EQ(f.thresholds->neg, t.neg);
  trainers::write_round_file(dir + "/round_1.json", 1, labels);
  EXPECT_FALSE(trainers::read_round_file(dir + "/round_1.json").thresholds.has_value());
  // A broken record is named.
  std::string text = trainers::round_to_text(2, labels, &t);
  const size_t at = text.find("0.61");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 4, "0.1");
  STAL3D_EXPECT_THROWS_WITH(trainers::round_from_text(text, "r.json"), "r.json: thresholds: pseudo-label thresholds: class 1 has neg 0.2 above pos 0.1");
  fs::remove_all(dir);
}

TEST(PseudoLabelThresholds, EachBandWithOneValueForAllClasses) {
  PseudoLabelThresholds t;
  t.pos = {0.5};
  t.neg = {0.25};
  // Below neg: dropped; [neg, pos): ignored; >= pos: positive (each edge belongs to the band above).
  const auto p = predictions({0.125f, 0.25f, 0.375f, 0.5f, 0.875f}, {1, 2, 3, 1, 2});
  const PseudoBoxes out = trainers::select_pseudo_labels(p, t);
  ASSERT_EQ(out.size(), 4);
  EXPECT_EQ(ints(out.classes), (std::vector<int64_t>{-2, -3, 1, 2}));
  EXPECT_TRUE(at::equal(out.boxes, p.boxes.slice(0, 1)));
  EXPECT_TRUE(at::equal(out.scores, p.scores.slice(0, 1)));
  EXPECT_TRUE(at::equal(out.cls_scores, p.cls_scores.slice(0, 1)));
  EXPECT_TRUE(at::equal(out.iou_scores, p.iou_scores.slice(0, 1)));
  EXPECT_TRUE(at::equal(out.counters, at::zeros({4}, at::kLong)));
  EXPECT_EQ(out.num_positive(), 2);
  EXPECT_EQ(out.num_ignored(), 2);
  out.check("selected");
}

TEST(PseudoLabelThresholds, PerClassValues) {
  PseudoLabelThresholds t;
  t.pos = {0.625, 0.5, 0.5};  // Car, Pedestrian, Cyclist
  t.neg = {0.25, 0.375, 0.125};
  // Score 0.5: Car ignored, Pedestrian and Cyclist positive. Score 0.25: Car ignored (edge),
  // Pedestrian dropped, Cyclist ignored. Score 0.125: only the Cyclist survives (its neg edge).
  const auto p = predictions({0.5f, 0.5f, 0.5f, 0.25f, 0.25f, 0.25f, 0.125f, 0.125f, 0.625f},
                             {1, 2, 3, 1, 2, 3, 1, 3, 1});
  const PseudoBoxes out = trainers::select_pseudo_labels(p, t);
  EXPECT_EQ(ints(out.classes), (std::vector<int64_t>{-1, 2, 3, -1, -3, -3, 1}));
  EXPECT_FLOAT_EQ(out.boxes[4][0].item<float>(), 5 * 7.0f);  // the Cyclist at 0.25 is row 5
  EXPECT_DOUBLE_EQ(t.pos_for(1), 0.625);
  EXPECT_DOUBLE_EQ(t.neg_for(3), 0.125);
  STAL3D_EXPECT_THROWS_WITH(t.pos_for(4), "classes 1..3");
  STAL3D_EXPECT_THROWS_WITH(trainers::select_pseudo_labels(predictions({0.9f}, {4}), t), "got class 4");
  // No predictions at all: an empty set with the documented shapes.
  const PseudoBoxes none = trainers::select_pseudo_labels(nn::FramePredictions{}, t);
  EXPECT_TRUE(none.empty());
  EXPECT_EQ(none.boxes.size(1), 7);
}

TEST(PseudoLabelThresholds, Validation) {
  trainers::validate(PseudoLabelThresholds{{0.6}, {0.2}});
  trainers::validate(PseudoLabelThresholds{{0.6, 0.55, 0.55}, {0.2}});
  STAL3D_EXPECT_THROWS_WITH(trainers::validate(PseudoLabelThresholds{{0.6, 0.5}, {0.2, 0.2, 0.2}}),
                            "pos has 2 values and neg 3");
  STAL3D_EXPECT_THROWS_WITH(trainers::validate(PseudoLabelThresholds{{0.3}, {0.4}}), "neg 0.4 above pos 0.3");
  STAL3D_EXPECT_THROWS_WITH(trainers::validate(PseudoLabelThresholds{{1.5}, {0.2}}), "[0, 1]");
  STAL3D_EXPECT_THROWS_WITH(trainers::validate(PseudoLabelThresholds{{}, {0.2}}), "at least one value");
}

PseudoLabelMap random_labels(int64_t frames) {
  PseudoLabelMap map;
  for (int64_t f = 0; f < frames; ++f) {
    const int64_t m = f == 1 ? 0 : 1 + f % 4;  // frame 1 has no boxes
    PseudoBoxes p = PseudoBoxes::make_empty();
    p.boxes = at::randn({m, 7}, at::kFloat) * 10;
    p.classes = at::randint(1, 4, {m}, at::kLong) * (at::randint(0, 2, {m}, at::kLong) * 2 - 1);
    p.scores = at::rand({m}, at::kFloat);
    p.cls_scores = at::rand({m}, at::kFloat);
    p.iou_scores = at::rand({m}, at::kFloat);
    p.counters = at::randint(0, 3, {m}, at::kLong);
    char id[16];
    std::snprintf(id, sizeof id, "%06lld", static_cast<long long>(f));
    map[id] = p;
  }
  return map;
}

class RoundFile : public SeededTest {};

TEST_F(RoundFile, RoundTripIsExact) {
  const std::string dir = temp_dir("round");
  const PseudoLabelMap labels = random_labels(6);
  const std::string path = trainers::round_file_path(dir, 3);
  EXPECT_EQ(fs::path(path).filename(), "round_3.json");
  trainers::write_round_file(path, 3, labels);
  const trainers::RoundFile back = trainers::read_round_file(path);
  EXPECT_EQ(back.round, 3);
  ASSERT_EQ(back.labels.size(), labels.size());
  for (const auto& [id, p] : labels) {
    const PseudoBoxes& q = back.labels.at(id);
    EXPECT_TRUE(at::equal(p.boxes, q.boxes)) << id;  // bit-exact float32
    EXPECT_TRUE(at::equal(p.classes, q.classes)) << id;
    EXPECT_TRUE(at::equal(p.scores, q.scores)) << id;
    EXPECT_TRUE(at::equal(p.cls_scores, q.cls_scores)) << id;
    EXPECT_TRUE(at::equal(p.iou_scores, q.iou_scores)) << id;
    EXPECT_TRUE(at::equal(p.counters, q.counters)) << id;
  }
  // The per-frame counts are in the file for readers other than stal3d.
  std::ifstream in(path);
  const nlohmann::json j = nlohmann::json::parse(in);
  int64_t positive = 0;
  for (const auto& [id, p] : labels) {
    EXPECT_EQ(j["frames"][id]["num_positive"].get<int64_t>(), p.num_positive());
    EXPECT_EQ(j["frames"][id]["num_ignored"].get<int64_t>(), p.num_ignored());
    positive += p.num_positive();
  }
  EXPECT_EQ(j["totals"]["positive"].get<int64_t>(), positive);

  EXPECT_FALSE(trainers::latest_round(dir + "/missing").has_value());
  trainers::write_round_file(trainers::round_file_path(dir, 12), 12, {});
  trainers::write_round_file(trainers::round_file_path(dir, 0), 0, labels);
  EXPECT_EQ(trainers::latest_round(dir).value(), 12);
  EXPECT_TRUE(trainers::read_round_file(trainers::round_file_path(dir, 12)).labels.empty());
  fs::remove_all(dir);
}

TEST_F(RoundFile, CorruptFilesNameFileAndFrame) {
  const std::string dir = temp_dir("corrupt");
  const std::string path = trainers::round_file_path(dir, 1);
  trainers::write_round_file(path, 1, random_labels(3));
  std::ifstream in(path);
  const nlohmann::json good = nlohmann::json::parse(in);
  auto write = [&](const nlohmann::json& j) {
    std::ofstream(path) << j.dump();
  };
  nlohmann::json j = good;
  j["frames"]["000002"]["boxes"][0]["box"] = {1, 2, 3};
  write(j);
  STAL3D_EXPECT_THROWS_WITH(trainers::read_round_file(path), "frames.000002.boxes[0].box: expected 7 numbers");
  STAL3D_EXPECT_THROWS_WITH(trainers::read_round_file(path), path);
  j = good;
  j["frames"]["000000"]["num_positive"] = 99;
  write(j);
  STAL3D_EXPECT_THROWS_WITH(trainers::read_round_file(path), "frames.000000: num_positive 99");
  j = good;
  j["frames"]["000002"]["boxes"][1]["score"] = "high";
  write(j);
  STAL3D_EXPECT_THROWS_WITH(trainers::read_round_file(path), "frames.000002.boxes[1].score: expected a number");
  j = good;
  j["frames"]["000000"]["boxes"][0]["colour"] = 1;
  write(j);
  STAL3D_EXPECT_THROWS_WITH(trainers::read_round_file(path), "colour: unknown key");
  j = good;
  j["totals"]["frames"] = 7;
  write(j);
  STAL3D_EXPECT_THROWS_WITH(trainers::read_round_file(path), "totals (7 frames");
  std::ofstream(path) << good.dump().substr(0, 100);
  STAL3D_EXPECT_THROWS_WITH(trainers::read_round_file(path), "invalid JSON");
  STAL3D_EXPECT_THROWS_WITH(trainers::read_round_file(dir + "/none.json"), "cannot open pseudo-label file");
  // Non-finite values cannot be written.
  PseudoLabelMap bad = {{"x", make_boxes({{cube(0), 1, 0.5f}})}};
  bad["x"].scores[0] = std::nanf("");
  STAL3D_EXPECT_THROWS_WITH(trainers::write_round_file(path, 1, bad), "frame x box 0 has a non-finite value");
  fs::remove_all(dir);
}

// Axis-aligned boxes (heading 0): 3-D IoU from interval overlaps, independent of the ops.
double aligned_iou(const float* a, const float* b) {
  double inter = 1;
  for (int k = 0; k < 3; ++k) {
    const double lo = std::max(a[k] - a[k + 3] / 2.0, b[k] - b[k + 3] / 2.0);
    const double hi = std::min(a[k] + a[k + 3] / 2.0, b[k] + b[k + 3] / 2.0);
    inter *= std::max(0.0, hi - lo);
  }
  return inter / (a[3] * a[4] * a[5] + b[3] * b[4] * b[5] - inter);
}

class PseudoLabelQuality : public SeededTest {};

TEST_F(PseudoLabelQuality, HandMadeCase) {
  // Two GT Cars; positives: an exact copy (TP), a copy shifted by 0.5 (IoU 0.6 < 0.7: FP), and a
  // duplicate of the first (FP, its GT is taken). The ignored box on the missed Car covers it.
  trainers::GtBoxMap gt;
  const PseudoBoxes cars = make_boxes({{cube(0), 1, 1}, {cube(10), 1, 1}});
  gt["a"] = {cars.boxes, cars.classes};
  PseudoLabelMap labels = {{"a", make_boxes({{cube(0), 1, 0.9f},
                                            {cube(10.5f), 1, 0.8f},
                                            {cube(0), 1, 0.7f},
                                            {cube(10.2f), -1, 0.3f}})}};
  const auto q = trainers::pseudo_label_quality(labels, gt);
  const auto& car = q.classes.at(0);
  EXPECT_EQ(car.num_gt, 2);
  EXPECT_EQ(car.num_positive, 3);
  EXPECT_EQ(car.tp, 1);
  EXPECT_EQ(car.fp, 2);
  EXPECT_EQ(car.fn, 1);
  EXPECT_DOUBLE_EQ(car.precision, 1.0 / 3);
  EXPECT_DOUBLE_EQ(car.recall, 0.5);
  EXPECT_EQ(car.num_ignored, 1);
  EXPECT_EQ(car.ignored_on_missed_gt, 1);  // IoU 1.8 / 2.2 = 0.82
  EXPECT_EQ(q.classes.at(1).num_gt, 0);
  EXPECT_DOUBLE_EQ(q.classes.at(1).recall, 0);
  // At a Car threshold of 0.5 the shifted box matches as well.
  trainers::QualityOptions loose;
  loose.iou_thresholds = {0.5};
  EXPECT_EQ(trainers::pseudo_label_quality(labels, gt, loose).classes.at(0).tp, 2);
  labels["b"] = labels["a"];
  STAL3D_EXPECT_THROWS_WITH(trainers::pseudo_label_quality(labels, gt), "frame b has pseudo-labels but no ground truth");
}

TEST_F(PseudoLabelQuality, MatchesABruteForceCount) {
  // Random axis-aligned boxes on a small area so that many overlap, three classes, several frames.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> pos(0, 6), size(1, 3), score(0, 1);
  std::uniform_int_distribution<int> cls(1, 3), count(0, 7);
  trainers::GtBoxMap gt;
  PseudoLabelMap labels;
  const double thresh[3] = {0.7, 0.5, 0.5};
  int64_t tp[3] = {0, 0, 0}, n_gt[3] = {0, 0, 0}, n_pos[3] = {0, 0, 0};
  for (int f = 0; f < 12; ++f) {
    std::vector<Row> g, p;
    for (int i = count(rng); i > 0; --i)
      g.push_back({{pos(rng), pos(rng), 0, size(rng), size(rng), size(rng), 0}, cls(rng), 1});
    // Detections: jittered copies of most GT boxes plus clutter, some ignored.
    for (const Row& r : g)
      if (score(rng) < 0.8f) {
        Row d = r;
        for (int k = 0; k < 3; ++k) d.box[k] += (score(rng) - 0.5f) * 0.8f;
        d.score = score(rng);
        d.cls = score(rng) < 0.8f ? r.cls : -r.cls;
        p.push_back(d);
      }
    for (int i = count(rng) / 2; i > 0; --i)
      p.push_back({{pos(rng), pos(rng), 0, size(rng), size(rng), size(rng), 0}, cls(rng), score(rng)});
    const std::string id = std::to_string(f);
    const PseudoBoxes gb = make_boxes(g);
    gt[id] = {gb.boxes, gb.classes};
    labels[id] = make_boxes(p);
    // Brute force: per class, detections in descending score each take the best free GT.
    for (int c = 1; c <= 3; ++c) {
      std::vector<const Row*> dets;
      for (const Row& r : p)
        if (r.cls == c) dets.push_back(&r);
      std::stable_sort(dets.begin(), dets.end(), [](const Row* a, const Row* b) { return a->score > b->score; });
      std::vector<bool> used(g.size(), false);
      for (const Row* d : dets) {
        int best = -1;
        double best_iou = -1;
        for (size_t j = 0; j < g.size(); ++j) {
          if (used[j] || g[j].cls != c) continue;
          const double iou = aligned_iou(d->box.data(), g[j].box.data());
          if (iou >= thresh[c - 1] && iou > best_iou) {
            best = static_cast<int>(j);
            best_iou = iou;
          }
        }
        if (best >= 0) {
          used[static_cast<size_t>(best)] = true;
          ++tp[c - 1];
        }
      }
      n_pos[c - 1] += static_cast<int64_t>(dets.size());
      for (const Row& r : g) n_gt[c - 1] += r.cls == c;
    }
  }
  const auto q = trainers::pseudo_label_quality(labels, gt);
  int64_t tp_total = 0;
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(q.classes[c].tp, tp[c]) << "class " << c + 1;
    EXPECT_EQ(q.classes[c].num_gt, n_gt[c]);
    EXPECT_EQ(q.classes[c].num_positive, n_pos[c]);
    EXPECT_EQ(q.classes[c].fp, n_pos[c] - tp[c]);
    tp_total += tp[c];
  }
  EXPECT_GT(tp_total, 5);  // the case is not degenerate
  EXPECT_LT(tp_total, n_pos[0] + n_pos[1] + n_pos[2]);
  EXPECT_EQ(q.total.tp, tp_total);
}

}  // namespace
}  // namespace stal3d::test
