#include "stal3d/data/augment/object_size_normalization.h"

#include <ATen/ATen.h>

#include <cstdlib>

#include "stal3d/data/augment/box_points.h"

namespace stal3d::data::augment {

void ObjectSizeNormalization::apply(Frame& f, std::mt19937_64& /*rng: SN is not random*/) const {
  const int64_t m = f.gt_boxes.size(0);
  if (m == 0) return;
  at::Tensor keep = at::ones({m}, at::kBool);
  for (int64_t k = 0; k < m; ++k) {
    auto it = res_.find(std::abs(f.gt_classes[k].item<int64_t>()));
    if (it == res_.end()) continue;
    const auto& r = it->second;
    const Box7 box = box_row(f.gt_boxes, k);
    Box7 out = box;
    for (int d = 0; d < 3; ++d) out[3 + d] = box[3 + d] + r[d];
    if (out[3] <= 0 || out[4] <= 0 || out[5] <= 0) {
      keep[k] = false;
      continue;
    }
    out[2] = box[2] + r[2] / 2;
    const at::Tensor mask = points_in_box(f.points, box);
    transform_box_points(f.points, mask.nonzero().view({-1}), box, {out[3] / box[3], out[4] / box[4], out[5] / box[5]},
                         0.0, {out[0], out[1], out[2]});
    set_box_row(f.gt_boxes, k, out);
    if (r[0] > 0 || r[1] > 0 || r[2] > 0) remove_xor_points(f.points, mask, out);
  }
  if (!keep.all().item<bool>()) select_boxes(f, keep);
}

}  // namespace stal3d::data::augment
