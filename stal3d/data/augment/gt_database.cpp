#include "stal3d/data/augment/gt_database.h"

#include <ATen/ATen.h>

#include "stal3d/data/dataset.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::data::augment {

GtDatabase GtDatabase::build(const Dataset& dataset, const std::map<int64_t, int64_t>& min_points) {
  GtDatabase db;
  for (int64_t i = 0; i < dataset.size(); ++i) {
    const Frame f = dataset.load(i);
    const int64_t m = f.gt_boxes.size(0);
    if (m == 0) continue;
    const at::Tensor mask = ops::points_in_boxes_mask(f.points.narrow(1, 0, 3).contiguous(), f.gt_boxes);
    for (int64_t k = 0; k < m; ++k) {
      const int64_t cls = f.gt_classes[k].item<int64_t>();
      if (cls <= 0) continue;
      auto it = min_points.find(cls);
      const int64_t need = it == min_points.end() ? 1 : std::max<int64_t>(it->second, 1);
      const at::Tensor idx = mask[k].nonzero().view({-1});
      if (idx.size(0) < need) continue;
      GtDatabaseEntry e;
      e.box = f.gt_boxes[k].clone();
      e.points = f.points.index_select(0, idx).clone();
      e.points.narrow(1, 0, 3).sub_(e.box.narrow(0, 0, 3));
      e.class_id = cls;
      e.frame_id = f.id;
      db.add(std::move(e));
    }
  }
  return db;
}

const std::vector<GtDatabaseEntry>& GtDatabase::entries(int64_t class_id) const {
  static const std::vector<GtDatabaseEntry> kNone;
  auto it = by_class_.find(class_id);
  return it == by_class_.end() ? kNone : it->second;
}

int64_t GtDatabase::size() const {
  int64_t n = 0;
  for (const auto& kv : by_class_) n += static_cast<int64_t>(kv.second.size());
  return n;
}

}  // namespace stal3d::data::augment
