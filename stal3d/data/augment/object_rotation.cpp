#include "stal3d/data/augment/object_rotation.h"

#include <ATen/ATen.h>

#include <cmath>

#include "stal3d/data/augment/box_points.h"

namespace stal3d::data::augment {

void ObjectRotation::apply(Frame& f, std::mt19937_64& rng) const {
  const int64_t m = f.gt_boxes.size(0), t = num_tries_;
  if (m == 0) return;
  std::vector<bool> rotate(static_cast<size_t>(m));
  for (int64_t k = 0; k < m; ++k) rotate[k] = uniform01(rng) < prob_;
  std::vector<double> noise(static_cast<size_t>(m * t));
  for (auto& v : noise) v = uniform(rng, range_.lo, range_.hi);
  for (int64_t k = 0; k < m; ++k) {
    if (!rotate[k]) continue;
    const Box7 box = box_row(f.gt_boxes, k);
    int64_t pick = 0;
    if (m > 1) {
      at::Tensor cand = f.gt_boxes[k].unsqueeze(0).repeat({t, 1});
      cand.select(1, 6).add_(at::tensor(std::vector<double>(noise.begin() + k * t, noise.begin() + (k + 1) * t),
                                        at::kDouble).to(at::kFloat));
      pick = first_free_candidate(cand, f.gt_boxes, k);
      if (pick < 0) continue;
    }
    const double a = noise[k * t + pick];
    const at::Tensor mask = points_in_box(f.points, box);
    Box7 out = box;
    out[6] = box[6] + a;
    transform_box_points(f.points, mask.nonzero().view({-1}), box, {1, 1, 1}, a, {box[0], box[1], box[2]});
    set_box_row(f.gt_boxes, k, out);
    remove_xor_points(f.points, mask, out);
  }
}

void ObjectRotation::set_intensity(double factor) {
  if (std::abs(base_.centre()) < 1e-9) range_ = base_.scaled(factor);
}

}  // namespace stal3d::data::augment
