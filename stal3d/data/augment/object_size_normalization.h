#pragma once
// normalize_object_size = SN (ST3D normalize_object_size): new (l, w, h) = old +
// SIZE_RES of the box's class (|class id|; classes without a residual are left alone); the box's
// points scale anisotropically by new / old in its frame, the centre z rises by res_h / 2; boxes
// whose new size would not be positive are dropped; when any residual of the class is > 0, points
// inside exactly one of {old box points, new box} are removed.

#include <array>
#include <map>

#include "stal3d/data/augment/augmentation.h"

namespace stal3d::data::augment {

class ObjectSizeNormalization : public Augmentation {
 public:
  // Residuals by class id (1..K).
  explicit ObjectSizeNormalization(std::map<int64_t, std::array<double, 3>> size_res) : res_(std::move(size_res)) {}
  void apply(Frame& frame, std::mt19937_64& rng) const override;
  std::string name() const override { return "normalize_object_size"; }

 private:
  std::map<int64_t, std::array<double, 3>> res_;
};

}  // namespace stal3d::data::augment
