#pragma once
// OpenPCDet's random_world_flip: each listed axis independently with p = 0.5.
//   'x': y <- -y, heading <- -heading;  'y': x <- -x, heading <- -(heading + pi).

#include <vector>

#include "stal3d/data/augment/augmentation.h"

namespace stal3d::data::augment {

class WorldFlip : public Augmentation {
 public:
  explicit WorldFlip(std::vector<char> axes) : axes_(std::move(axes)) {}
  void apply(Frame& frame, std::mt19937_64& rng) const override;
  std::string name() const override { return "random_world_flip"; }

 private:
  std::vector<char> axes_;  // 'x' and / or 'y', drawn in this order
};

// The flips themselves (deterministic).
void flip_along_x(Frame& frame);
void flip_along_y(Frame& frame);

}  // namespace stal3d::data::augment
