#pragma once
// OpenPCDet's random_world_rotation: angle ~ U(range); points and box centres rotate about z,
// headings += angle. Curriculum: the half-width about 0 scales (symmetric ranges only).

#include "stal3d/data/augment/augmentation.h"

namespace stal3d::data::augment {

class WorldRotation : public Augmentation {
 public:
  explicit WorldRotation(SymmetricRange range) : base_(range), range_(range) {}
  void apply(Frame& frame, std::mt19937_64& rng) const override;
  void set_intensity(double factor) override;
  std::string name() const override { return "random_world_rotation"; }
  const SymmetricRange& range() const { return range_; }

 private:
  SymmetricRange base_, range_;
};

// Rotation of points (x, y columns) and boxes about z by `angle`, counter-clockwise (from +x towards +y).
void rotate_world(Frame& frame, double angle);

}  // namespace stal3d::data::augment
