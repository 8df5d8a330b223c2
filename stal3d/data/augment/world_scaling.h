#pragma once
// OpenPCDet's random_world_scaling: s ~ U(range), skipped (no draw) when the range is narrower than
// 1e-3; xyz and box [:6] times s. Curriculum: the half-width about 1 scales.

#include "stal3d/data/augment/augmentation.h"

namespace stal3d::data::augment {

class WorldScaling : public Augmentation {
 public:
  explicit WorldScaling(SymmetricRange range) : base_(range), range_(range) {}
  void apply(Frame& frame, std::mt19937_64& rng) const override;
  void set_intensity(double factor) override;
  std::string name() const override { return "random_world_scaling"; }
  const SymmetricRange& range() const { return range_; }

 private:
  SymmetricRange base_, range_;
};

void scale_world(Frame& frame, double scale);

}  // namespace stal3d::data::augment
