#pragma once
// random_object_rotation (ST3D rotate_objects): each box with probability `prob` (all
// [M] draws first, then [M, tries] angles ~ U(range)); the first candidate heading whose box has
// BEV IoU 0 with every other box is used; the box's points rotate about its centre and points
// inside exactly one of {old box points, rotated box} are removed. Curriculum: half-width about 0.

#include "stal3d/data/augment/augmentation.h"

namespace stal3d::data::augment {

class ObjectRotation : public Augmentation {
 public:
  ObjectRotation(SymmetricRange range, double prob, int64_t num_tries)
      : base_(range), range_(range), prob_(prob), num_tries_(num_tries) {}
  void apply(Frame& frame, std::mt19937_64& rng) const override;
  void set_intensity(double factor) override;
  std::string name() const override { return "random_object_rotation"; }
  const SymmetricRange& range() const { return range_; }

 private:
  SymmetricRange base_, range_;
  double prob_;
  int64_t num_tries_;
};

}  // namespace stal3d::data::augment
