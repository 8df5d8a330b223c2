#include "stal3d/data/collate.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include "stal3d/ops/voxelize.h"

namespace stal3d::data {

std::vector<int64_t> random_permutation(int64_t n, std::mt19937_64& rng) {
  std::vector<int64_t> p(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) p[i] = i;
  for (int64_t i = n - 1; i > 0; --i) std::swap(p[i], p[rng() % static_cast<uint64_t>(i + 1)]);
  return p;
}

nn::Batch collate(const std::vector<Frame>& frames, const VoxelGridOptions& voxels, bool is_target,
                  std::mt19937_64* shuffle_rng) {
  TORCH_CHECK(!frames.empty(), "collate: expected at least one frame");
  TORCH_CHECK(voxels.voxel_size.size() == 3, "collate: voxel_size needs 3 values, got ", voxels.voxel_size.size());
  TORCH_CHECK(voxels.point_cloud_range.size() == 6, "collate: point_cloud_range needs 6 values, got ",
              voxels.point_cloud_range.size());
  const int64_t b = static_cast<int64_t>(frames.size());
  std::vector<at::Tensor> vox, nums, coords, points;
  int64_t max_boxes = 1;  // at least one (padding) row, so [B, M, 7] is never empty in M
  for (int64_t i = 0; i < b; ++i) {
    const Frame& f = frames[i];
    TORCH_CHECK(f.points.defined() && f.points.dim() == 2 && f.points.size(1) >= 3, "collate: frame '", f.id,
                "': points must be [N, C >= 3]");
    TORCH_CHECK(f.points.size(1) == frames[0].points.size(1), "collate: frame '", f.id, "' has ", f.points.size(1),
                " point columns, frame '", frames[0].id, "' has ", frames[0].points.size(1));
    at::Tensor pts = f.points;
    if (shuffle_rng && pts.size(0) > 1) {
      auto perm = random_permutation(pts.size(0), *shuffle_rng);
      pts = pts.index_select(0, at::from_blob(perm.data(), {pts.size(0)}, at::kLong));
    }
    pts = pts.contiguous();
    auto [v, c, n] = ops::voxelize(pts, voxels.voxel_size, voxels.point_cloud_range, voxels.max_points_per_voxel,
                                   voxels.max_voxels);
    points.push_back(pts);
    vox.push_back(v);
    nums.push_back(n);
    coords.push_back(at::cat({at::full({c.size(0), 1}, i, at::kInt), c}, 1));
    max_boxes = std::max(max_boxes, f.gt_boxes.defined() ? f.gt_boxes.size(0) : int64_t{0});
  }
  nn::Batch batch;
  batch.voxels = at::cat(vox, 0);
  batch.num_points = at::cat(nums, 0);
  batch.coords = at::cat(coords, 0);
  batch.batch_size = b;
  batch.points = std::move(points);
  batch.gt_boxes = at::zeros({b, max_boxes, 7}, at::kFloat);
  batch.gt_classes = at::zeros({b, max_boxes}, at::kLong);
  for (int64_t i = 0; i < b; ++i) {
    const Frame& f = frames[i];
    batch.frame_ids.push_back(f.id);
    const int64_t m = f.gt_boxes.defined() ? f.gt_boxes.size(0) : 0;
    if (m == 0) continue;
    TORCH_CHECK(f.gt_classes.defined() && f.gt_classes.size(0) == m, "collate: frame '", f.id, "': ", m,
                " boxes but ", f.gt_classes.defined() ? f.gt_classes.size(0) : 0, " classes");
    batch.gt_boxes[i].narrow(0, 0, m).copy_(f.gt_boxes);
    batch.gt_classes[i].narrow(0, 0, m).copy_(f.gt_classes);
  }
  batch.is_target = at::full({b}, is_target, at::kBool);
  return batch;
}

}  // namespace stal3d::data
