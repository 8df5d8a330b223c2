#pragma once
// Frames -> the detector's typed Batch: per-frame voxelization (optional point shuffle first, as
// OpenPCDet's shuffle_points in training), coords with the batch index, GT boxes padded to the
// largest frame (zero rows, class 0).

#include <cstdint>
#include <random>
#include <vector>

#include "stal3d/data/frame.h"
#include "stal3d/modules/detectors/batch.h"

namespace stal3d::data {

struct VoxelGridOptions { std::vector<double> voxel_size, point_cloud_range; int64_t max_points_per_voxel = 5, max_voxels = 16000; };

// gt_boxes [B, max(Mmax, 1), 7]; a frame's points are shuffled with shuffle_rng when given.
nn::Batch collate(const std::vector<Frame>& frames, const VoxelGridOptions& voxels, bool is_target,
                  std::mt19937_64* shuffle_rng /* nullptr = no point shuffle */);

// A deterministic permutation of [0, n) (Fisher-Yates on rng; identical on every platform, unlike
// std::shuffle).
std::vector<int64_t> random_permutation(int64_t n, std::mt19937_64& rng);

}  // namespace stal3d::data
