#pragma once
// random_object_scaling = ROS (ST3D scale_pre_object): per box `num_tries` isotropic
// candidate factors ~ U(range), drawn for all boxes first ([M, tries] row-major); with more than one
// box the first candidate whose scaled box has BEV IoU 0 with every other box is used (none: the box
// is left alone). The box's points are scaled in its frame, the centre z rises by (new_h - h) / 2 so
// the bottom stays on the ground, and for factors > 1 points inside exactly one of {old box points,
// new box} are removed. Curriculum: the half-width about 1 scales.

#include "stal3d/data/augment/augmentation.h"

namespace stal3d::data::augment {

class ObjectScaling : public Augmentation {
 public:
  ObjectScaling(SymmetricRange range, int64_t num_tries) : base_(range), range_(range), num_tries_(num_tries) {}
  void apply(Frame& frame, std::mt19937_64& rng) const override;
  void set_intensity(double factor) override;
  std::string name() const override { return "random_object_scaling"; }
  const SymmetricRange& range() const { return range_; }

 private:
  SymmetricRange base_, range_;
  int64_t num_tries_;
};

}  // namespace stal3d::data::augment
