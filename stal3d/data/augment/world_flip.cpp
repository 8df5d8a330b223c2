#include "stal3d/data/augment/world_flip.h"

#include <ATen/ATen.h>

namespace stal3d::data::augment {

void flip_along_x(Frame& f) {
  f.points.select(1, 1).neg_();
  if (f.gt_boxes.size(0) == 0) return;
  f.gt_boxes.select(1, 1).neg_();
  f.gt_boxes.select(1, 6).neg_();
}

void flip_along_y(Frame& f) {
  constexpr double kPi = 3.14159265358979323846;
  f.points.select(1, 0).neg_();
  if (f.gt_boxes.size(0) == 0) return;
  f.gt_boxes.select(1, 0).neg_();
  at::Tensor h = f.gt_boxes.select(1, 6);
  h.add_(kPi).neg_();
}

void WorldFlip::apply(Frame& frame, std::mt19937_64& rng) const {
  for (char axis : axes_) {
    if (uniform01(rng) >= 0.5) continue;
    if (axis == 'x') flip_along_x(frame);
    else flip_along_y(frame);
  }
}

}  // namespace stal3d::data::augment
