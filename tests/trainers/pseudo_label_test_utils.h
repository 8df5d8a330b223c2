#pragma once
// Hand-made pseudo-label sets for the trainer tests.

#include <ATen/ATen.h>

#include <array>
#include <vector>

#include "stal3d/trainers/pseudo_label/pseudo_label_set.h"

namespace stal3d::test {

struct Row {
  std::array<float, 7> box;
  int64_t cls;
  float score;
  int64_t counter = 0;
};

// A 2 x 2 x 2 axis-aligned cube centred at (x, y, 0): two of them shifted by d < 2 along x have
// 3-D IoU (2 - d) / (2 + d) (d = 1: 1/3, d = 0.5: 0.6, d = 1.8: 0.0526).
inline std::array<float, 7> cube(float x, float y = 0) { return {x, y, 0, 2, 2, 2, 0}; }

// cls_score = score / 2 and iou_score = score / 4, so a test sees which box they came from.
inline trainers::PseudoBoxes make_boxes(const std::vector<Row>& rows) {
  trainers::PseudoBoxes p = trainers::PseudoBoxes::make_empty();
  const int64_t m = static_cast<int64_t>(rows.size());
  p.boxes = at::zeros({m, 7}, at::kFloat);
  p.classes = at::zeros({m}, at::kLong);
  p.scores = at::zeros({m}, at::kFloat);
  p.cls_scores = at::zeros({m}, at::kFloat);
  p.iou_scores = at::zeros({m}, at::kFloat);
  p.counters = at::zeros({m}, at::kLong);
  for (int64_t i = 0; i < m; ++i) {
    const Row& r = rows[static_cast<size_t>(i)];
    for (int k = 0; k < 7; ++k) p.boxes[i][k] = r.box[k];
    p.classes[i] = r.cls;
    p.scores[i] = r.score;
    p.cls_scores[i] = r.score / 2;
    p.iou_scores[i] = r.score / 4;
    p.counters[i] = r.counter;
  }
  return p;
}

inline float x_of(const trainers::PseudoBoxes& p, int64_t i) { return p.boxes[i][0].item<float>(); }
inline int64_t cls_of(const trainers::PseudoBoxes& p, int64_t i) { return p.classes[i].item<int64_t>(); }
inline float score_of(const trainers::PseudoBoxes& p, int64_t i) { return p.scores[i].item<float>(); }
inline int64_t counter_of(const trainers::PseudoBoxes& p, int64_t i) { return p.counters[i].item<int64_t>(); }

}  // namespace stal3d::test
