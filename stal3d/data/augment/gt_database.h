#pragma once
// The GT-sampling database (OpenPCDet create_groundtruth_database): every labelled box of a dataset
// with its interior points, stored relative to the box centre. Built once from a Dataset's
// prepared frames (shifted frame, config point features), in memory.

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <vector>

namespace stal3d::data {
class Dataset;
}

namespace stal3d::data::augment {

struct GtDatabaseEntry {
  at::Tensor box;      // [7] float32, where the object was
  at::Tensor points;   // [n, C] float32, xyz relative to the box centre
  int64_t class_id = 0;  // 1..K
  std::string frame_id;
};

class GtDatabase {
 public:
  // Keeps boxes with a positive class and at least min_points[class] interior points (default 1).
  static GtDatabase build(const Dataset& dataset, const std::map<int64_t, int64_t>& min_points);
  void add(GtDatabaseEntry entry) { by_class_[entry.class_id].push_back(std::move(entry)); }
  const std::vector<GtDatabaseEntry>& entries(int64_t class_id) const;
  int64_t size() const;

 private:
  std::map<int64_t, std::vector<GtDatabaseEntry>> by_class_;
};

}  // namespace stal3d::data::augment
