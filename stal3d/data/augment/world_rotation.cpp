#include "stal3d/data/augment/world_rotation.h"

#include <ATen/ATen.h>

#include <cmath>

namespace stal3d::data::augment {
namespace {

void rotate_xy(at::Tensor t, double c, double s) {
  const at::Tensor x = t.select(1, 0).clone(), y = t.select(1, 1).clone();
  t.select(1, 0).copy_(x * c - y * s);
  t.select(1, 1).copy_(x * s + y * c);
}

}  // namespace

void rotate_world(Frame& f, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  rotate_xy(f.points, c, s);
  if (f.gt_boxes.size(0) == 0) return;
  rotate_xy(f.gt_boxes, c, s);
  f.gt_boxes.select(1, 6).add_(angle);
}

void WorldRotation::apply(Frame& frame, std::mt19937_64& rng) const {
  rotate_world(frame, uniform(rng, range_.lo, range_.hi));
}

void WorldRotation::set_intensity(double factor) {
  if (std::abs(base_.centre()) < 1e-9) range_ = base_.scaled(factor);
}

}  // namespace stal3d::data::augment
