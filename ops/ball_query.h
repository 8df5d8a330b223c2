#pragma once
#include <ATen/core/Tensor.h>

#include <cstdint>

namespace stal3d::ops {

// Ball query over stacked frames (OpenPCDet's pointnet2_stack `ball_query`), the neighbourhoods of
// PointNet++ set abstraction. xyz: [N, 3] points of B frames one after the other, xyz_batch_cnt:
// [B] int points per frame; new_xyz: [M, 3] query centres, new_xyz_batch_cnt: [B] int. A query
// sees only the points of its own frame.
//
// Returns [M, nsample] int64: for each query, the first nsample points (in xyz order) whose
// squared distance is < radius^2 (strict). Slots past the last found point repeat the first one
// found, and a query that finds none gets -1 in every slot (OpenPCDet marks those balls empty and
// zeroes their features; stal3d::group_points reads -1 as zeros). Indices are rows of xyz, not
// offsets inside the frame as in OpenPCDet's stack kernels.
at::Tensor ball_query(const at::Tensor& xyz, const at::Tensor& xyz_batch_cnt, const at::Tensor& new_xyz,
                      const at::Tensor& new_xyz_batch_cnt, double radius, int64_t nsample);

}  // namespace stal3d::ops
