#include "stal3d/data/augment/object_scaling.h"

#include <ATen/ATen.h>

#include <cmath>

#include "stal3d/data/augment/box_points.h"

namespace stal3d::data::augment {

void ObjectScaling::apply(Frame& f, std::mt19937_64& rng) const {
  const int64_t m = f.gt_boxes.size(0), t = num_tries_;
  if (m == 0) return;
  std::vector<double> noise(static_cast<size_t>(m * t));
  for (auto& v : noise) v = uniform(rng, range_.lo, range_.hi);
  for (int64_t k = 0; k < m; ++k) {
    const Box7 box = box_row(f.gt_boxes, k);
    int64_t pick = 0;
    if (m > 1) {
      at::Tensor cand = f.gt_boxes[k].unsqueeze(0).repeat({t, 1});
      const at::Tensor factors = at::tensor(std::vector<double>(noise.begin() + k * t, noise.begin() + (k + 1) * t),
                                            at::kDouble).to(at::kFloat).unsqueeze(1);
      cand.narrow(1, 3, 3).mul_(factors);
      pick = first_free_candidate(cand, f.gt_boxes, k);
      if (pick < 0) continue;
    }
    const double s = static_cast<float>(noise[k * t + pick]);
    const at::Tensor mask = points_in_box(f.points, box);
    Box7 out = box;
    for (int d = 3; d < 6; ++d) out[d] = box[d] * s;
    out[2] = box[2] + (out[5] - box[5]) / 2;
    transform_box_points(f.points, mask.nonzero().view({-1}), box, {s, s, s}, 0.0, {out[0], out[1], out[2]});
    set_box_row(f.gt_boxes, k, out);
    if (s > 1) remove_xor_points(f.points, mask, out);
  }
}

void ObjectScaling::set_intensity(double factor) {
  if (std::abs(base_.centre() - 1.0) < 1e-9) range_ = base_.scaled(factor);
}

}  // namespace stal3d::data::augment
