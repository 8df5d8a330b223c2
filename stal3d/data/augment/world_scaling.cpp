#include "stal3d/data/augment/world_scaling.h"

#include <ATen/ATen.h>

#include <cmath>

namespace stal3d::data::augment {

void scale_world(Frame& f, double s) {
  f.points.narrow(1, 0, 3).mul_(s);
  if (f.gt_boxes.size(0) > 0) f.gt_boxes.narrow(1, 0, 6).mul_(s);
}

void WorldScaling::apply(Frame& frame, std::mt19937_64& rng) const {
  if (range_.hi - range_.lo < 1e-3) return;
  scale_world(frame, uniform(rng, range_.lo, range_.hi));
}

void WorldScaling::set_intensity(double factor) {
  if (std::abs(base_.centre() - 1.0) < 1e-9) range_ = base_.scaled(factor);
}

}  // namespace stal3d::data::augment
