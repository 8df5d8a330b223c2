// CPU kernels of stal3d::voxelize and stal3d::mean_vfe.
//
// Voxelize runs in three passes: (1) per-point linear voxel keys, in parallel; (2) first-come voxel
// ids and slots, one thread per partition of the cells (each partition sees its points in array
// order, which is all the semantics depend on), then a merge of the partitions' voxel lists by
// first appearance; (3) copy of the accepted points into their slots, in parallel. Pass 2 uses
// open-addressing tables sized to the number of points (L2-resident for a LiDAR frame) instead of
// a dense grid: a dense KITTI grid has 90M cells and a fresh one costs over a second of page faults
// on this class of machine. The tables and the per-point scratch live in thread-local workspaces that are reset sparsely after each call,
// so steady-state calls allocate nothing but their outputs.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/util/Exception.h>
#include <torch/library.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "ops/check.h"
#include "stal3d/ops/voxelize.h"

namespace stal3d::ops {
namespace {

// Linear voxel key (z * gy + y) * gx + x; 32 bits whenever the grid allows (KITTI's 90M cells do),
// which halves the table and keeps it L2-resident.
template <typename Key>
struct Slot {
  Key key;
  int32_t voxel;
};

// One partition of the cells: its own open-addressing table and its voxels in order of first
// appearance (within the partition).
template <typename Key>
struct Partition {
  std::vector<Slot<Key>> table;      // capacity a power of 2, key kOutside = free
  std::vector<Key> voxel_key;        // per local voxel: its key
  std::vector<uint32_t> voxel_slot;  // per local voxel: its table slot, for the sparse reset
  std::vector<int32_t> voxel_count;  // per local voxel: points accepted
  std::vector<int64_t> voxel_first;  // per local voxel: index of its first point
  std::vector<int32_t> global_id;    // per local voxel: output row, or -1 beyond max_voxels
  int64_t num_voxels = 0;
  int64_t num_points = 0;            // in-range points that fall in this partition
};

template <typename Key>
struct VoxelizeWorkspace {
  std::vector<Key> point_key;        // per point: linear key, or kOutside
  std::vector<uint8_t> point_part;   // per point: partition of its cell
  std::vector<int32_t> point_voxel;  // per point: local voxel id in its partition, or -1
  std::vector<int32_t> point_slot;   // per point: slot within its voxel
  std::vector<Partition<Key>> parts;
  std::vector<std::pair<int32_t, int32_t>> order;  // output row -> (partition, local voxel)
};

template <typename Key>
VoxelizeWorkspace<Key>& workspace() {
  thread_local VoxelizeWorkspace<Key> ws;
  return ws;
}

template <typename Key>
constexpr Key kOutside = std::numeric_limits<Key>::max();

inline uint32_t hash_slot(uint64_t key, int shift) {
  return static_cast<uint32_t>((key * 0x9E3779B97F4A7C15ull) >> shift);
}

// Cells are split into stripes of 16 y-rows dealt round-robin to the partitions: consecutive LiDAR
// returns stay in one stripe for long runs, so the "is this point mine" test is well predicted.
constexpr int kStripeShift = 4;

// First-come voxel assignment restricted to one partition. The semantics only depend on the order
// of points within a voxel and on the order of first appearances, both preserved here; the
// global voxel ids and the max_voxels cap are applied afterwards by merging the partitions' lists.
template <typename Key>
void assign_partition(Partition<Key>& part, int t, const Key* key, const uint8_t* owner, int64_t n,
                      int32_t cap_points, int32_t* point_voxel, int32_t* point_slot) {
  const int64_t expected = std::max<int64_t>(1, part.num_points);
  int bits = 8;
  while ((int64_t(1) << bits) < expected + expected / 2) ++bits;
  const int64_t capacity = int64_t(1) << bits;
  if (static_cast<int64_t>(part.table.size()) < capacity) part.table.assign(capacity, {kOutside<Key>, 0});
  if (static_cast<int64_t>(part.voxel_key.size()) < expected || part.voxel_first.size() < size_t(expected) + 1) {
    part.voxel_key.resize(expected);
    part.voxel_slot.resize(expected);
    part.voxel_count.resize(expected);
    part.voxel_first.resize(expected + 1);  // + a merge sentinel
    part.global_id.resize(expected);
  }
  // A larger table from an earlier call is used with this call's mask: only its first `capacity`
  // slots are touched, and they are reset below.
  const uint32_t mask = static_cast<uint32_t>(capacity - 1);
  const int shift = 64 - bits;
  Slot<Key>* table = part.table.data();
  Key* vkey = part.voxel_key.data();
  uint32_t* vslot = part.voxel_slot.data();
  int32_t* vcount = part.voxel_count.data();
  int64_t* vfirst = part.voxel_first.data();
  int64_t num = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (owner[i] != t) continue;
    const Key k = key[i];
    uint32_t slot = hash_slot(k, shift);
    while (table[slot].key != kOutside<Key> && table[slot].key != k) slot = (slot + 1) & mask;
    // Hit or new voxel is a coin flip for LiDAR data, so it is resolved with selects instead of a
    // branch; re-writing an existing voxel's entries with the same values is harmless.
    const bool is_new = table[slot].key != k;
    const int32_t v = is_new ? static_cast<int32_t>(num) : table[slot].voxel;
    table[slot] = {k, v};
    vkey[v] = k;
    vslot[v] = slot;
    vfirst[v] = is_new ? i : vfirst[v];
    num += is_new;
    const int32_t count = is_new ? 0 : vcount[v];
    const bool accepted = count < cap_points;
    point_voxel[i] = accepted ? v : -1;
    point_slot[i] = count;
    vcount[v] = count + accepted;
  }
  for (int64_t v = 0; v < num; ++v) table[vslot[v]].key = kOutside<Key>;
  part.num_voxels = num;
}

template <typename T, typename Key>
std::tuple<at::Tensor, at::Tensor, at::Tensor> voxelize_impl(const at::Tensor& points,
                                                             const std::array<int64_t, 3>& grid,
                                                             c10::ArrayRef<double> voxel_size,
                                                             c10::ArrayRef<double> range,
                                                             int64_t max_points, int64_t max_voxels) {
  const int64_t n = points.size(0);
  const int64_t c = points.size(1);
  const T* pts = points.data_ptr<T>();
  VoxelizeWorkspace<Key>& ws = workspace<Key>();
  if (static_cast<int64_t>(ws.point_key.size()) < n) {
    ws.point_key.resize(n);
    ws.point_part.resize(n);
    ws.point_voxel.resize(n);
    ws.point_slot.resize(n);
  }
  // Small clouds are not worth a second thread.
  // A power of two of partitions (at most 8), so the partition of a cell is a mask, not a division.
  const int64_t wanted = std::clamp<int64_t>(n / 16384, 1, std::min(at::get_num_threads(), 8));
  int parts = 1;
  while (parts * 2 <= wanted) parts *= 2;
  if (static_cast<int>(ws.parts.size()) < parts) ws.parts.resize(parts);

  // Pass 1: keys and partitions, branch-free so it vectorizes. Arithmetic in the points' dtype, as
  // the reference voxelizers do, so boundary points fall in the same cell.
  const T vx = static_cast<T>(voxel_size[0]), vy = static_cast<T>(voxel_size[1]),
          vz = static_cast<T>(voxel_size[2]);
  const T x0 = static_cast<T>(range[0]), y0 = static_cast<T>(range[1]), z0 = static_cast<T>(range[2]);
  const T gx = static_cast<T>(grid[0]), gy = static_cast<T>(grid[1]), gz = static_cast<T>(grid[2]);
  const Key sx = 1, sy = static_cast<Key>(grid[0]), sz = static_cast<Key>(grid[0] * grid[1]);
  std::atomic<bool> non_finite{false};
  std::array<std::atomic<int64_t>, 8> part_points;
  for (auto& count : part_points) count.store(0);
  Key* key = ws.point_key.data();
  uint8_t* owner = ws.point_part.data();
  // A compile-time row stride for the common layouts (x, y, z[, intensity]) lets the loop vectorize.
  auto key_pass = [&](auto stride_tag) {
    constexpr int64_t kStride = decltype(stride_tag)::value;
    const int64_t stride = kStride > 0 ? kStride : c;
    at::parallel_for(0, n, 8192, [&](int64_t begin, int64_t end) {
      bool bad = false;
      int64_t counts[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      for (int64_t i = begin; i < end; ++i) {
        const T* p = pts + i * stride;
        const T fx = std::floor((p[0] - x0) / vx);
        const T fy = std::floor((p[1] - y0) / vy);
        const T fz = std::floor((p[2] - z0) / vz);
        const bool inside = fx >= 0 && fx < gx && fy >= 0 && fy < gy && fz >= 0 && fz < gz;
        const Key ix = static_cast<Key>(inside ? fx : T(0)), iy = static_cast<Key>(inside ? fy : T(0)),
                  iz = static_cast<Key>(inside ? fz : T(0));
        key[i] = inside ? iz * sz + iy * sy + ix * sx : kOutside<Key>;
        const int part = static_cast<int>((iy >> kStripeShift) & static_cast<Key>(parts - 1));
        // Points outside the grid belong to no partition (255).
        owner[i] = inside ? static_cast<uint8_t>(part) : uint8_t(255);
        for (int t = 0; t < 8; ++t) counts[t] += inside && part == t;
        bad |= !(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]));
      }
      for (int t = 0; t < parts; ++t) part_points[t] += counts[t];
      if (bad) non_finite = true;
    });
  };
  if (c == 4) {
    key_pass(std::integral_constant<int64_t, 4>{});
  } else if (c == 3) {
    key_pass(std::integral_constant<int64_t, 3>{});
  } else {
    key_pass(std::integral_constant<int64_t, 0>{});
  }
  if (non_finite.load()) {
    for (int64_t i = 0; i < n; ++i) {
      const T* p = pts + i * c;
      TORCH_CHECK(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]),
                  "stal3d::voxelize: points must have finite x, y, z, got a NaN or Inf in row ", i);
    }
  }

  // Pass 2: first-come voxels per partition, one thread each.
  for (int t = 0; t < parts; ++t) ws.parts[t].num_points = part_points[t].load();
  const int32_t cap_points = static_cast<int32_t>(max_points);
  int32_t* pvoxel = ws.point_voxel.data();
  int32_t* pslot = ws.point_slot.data();
  at::parallel_for(0, parts, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t)
      assign_partition<Key>(ws.parts[t], static_cast<int>(t), key, owner, n, cap_points, pvoxel, pslot);
  });

  // Merge the partitions' voxel lists by first appearance: output rows in global first-come order,
  // and voxels past max_voxels dropped, exactly as a serial pass that stops creating voxels.
  int64_t total = 0;
  for (int t = 0; t < parts; ++t) total += ws.parts[t].num_voxels;
  const int64_t num_voxels = std::min(total, max_voxels);
  ws.order.resize(num_voxels);
  {
    std::array<int64_t, 8> head{};
    if (parts == 1) {
      Partition<Key>& pt = ws.parts[0];
      for (int64_t g = 0; g < num_voxels; ++g) {
        pt.global_id[g] = static_cast<int32_t>(g);
        ws.order[g] = {0, static_cast<int32_t>(g)};
      }
      head[0] = num_voxels;
    } else if (parts == 2) {
      // Which list holds the next first appearance is a coin flip, so the two-way merge uses
      // selects; the sentinels past each list's end never win.
      Partition<Key>& p0 = ws.parts[0];
      Partition<Key>& p1 = ws.parts[1];
      p0.voxel_first[p0.num_voxels] = std::numeric_limits<int64_t>::max();
      p1.voxel_first[p1.num_voxels] = std::numeric_limits<int64_t>::max();
      int64_t a = 0, b = 0;
      for (int64_t g = 0; g < num_voxels; ++g) {
        const bool from_b = p1.voxel_first[b] < p0.voxel_first[a];
        const int64_t local = from_b ? b : a;
        (from_b ? p1 : p0).global_id[local] = static_cast<int32_t>(g);
        ws.order[g] = {static_cast<int32_t>(from_b), static_cast<int32_t>(local)};
        a += !from_b;
        b += from_b;
      }
      head[0] = a;
      head[1] = b;
    } else {
      for (int64_t g = 0; g < num_voxels; ++g) {
        int best = 0;
        int64_t best_first = std::numeric_limits<int64_t>::max();
        for (int t = 0; t < parts; ++t) {
          const Partition<Key>& pt = ws.parts[t];
          if (head[t] < pt.num_voxels && pt.voxel_first[head[t]] < best_first) {
            best = t;
            best_first = pt.voxel_first[head[t]];
          }
        }
        ws.parts[best].global_id[head[best]] = static_cast<int32_t>(g);
        ws.order[g] = {best, static_cast<int32_t>(head[best])};
        ++head[best];
      }
    }
    for (int t = 0; t < parts; ++t)
      for (int64_t v = head[t]; v < ws.parts[t].num_voxels; ++v) ws.parts[t].global_id[v] = -1;
  }

  // Pass 3: outputs.
  at::Tensor voxels = at::zeros({num_voxels, max_points, c}, points.options());
  at::Tensor coords = at::empty({num_voxels, 3}, points.options().dtype(at::kInt));
  at::Tensor num_points = at::empty({num_voxels}, points.options().dtype(at::kInt));
  T* out = voxels.data_ptr<T>();
  at::parallel_for(0, n, 16384, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      if (owner[i] == 255 || pvoxel[i] < 0) continue;
      const int32_t g = ws.parts[owner[i]].global_id[pvoxel[i]];
      if (g < 0) continue;
      T* o = out + (static_cast<int64_t>(g) * max_points + pslot[i]) * c;
      const T* p = pts + i * c;
      for (int64_t j = 0; j < c; ++j) o[j] = p[j];
    }
  });
  int32_t* co = coords.data_ptr<int32_t>();
  int32_t* np = num_points.data_ptr<int32_t>();
  // Integer division does not vectorize; a double reciprocal with a remainder fix-up does, and is
  // exact for keys below 2^53.
  const double inv_sz = 1.0 / static_cast<double>(sz), inv_sy = 1.0 / static_cast<double>(sy);
  at::parallel_for(0, num_voxels, 8192, [&](int64_t begin, int64_t end) {
  for (int64_t v = begin; v < end; ++v) {
    const Partition<Key>& pt = ws.parts[ws.order[v].first];
    const int32_t local = ws.order[v].second;
    const int64_t k = static_cast<int64_t>(pt.voxel_key[local]);
    int64_t z = static_cast<int64_t>(static_cast<double>(k) * inv_sz);
    int64_t r = k - z * static_cast<int64_t>(sz);
    z += (r >= static_cast<int64_t>(sz)) - (r < 0);
    r = k - z * static_cast<int64_t>(sz);
    int64_t y = static_cast<int64_t>(static_cast<double>(r) * inv_sy);
    int64_t x = r - y * static_cast<int64_t>(sy);
    y += (x >= static_cast<int64_t>(sy)) - (x < 0);
    x = r - y * static_cast<int64_t>(sy);
    co[3 * v + 0] = static_cast<int32_t>(z);
    co[3 * v + 1] = static_cast<int32_t>(y);
    co[3 * v + 2] = static_cast<int32_t>(x);
    np[v] = pt.voxel_count[local];
  }
  });
  return {voxels, coords, num_points};
}

std::tuple<at::Tensor, at::Tensor, at::Tensor> voxelize_cpu(const at::Tensor& points,
                                                            c10::ArrayRef<double> voxel_size,
                                                            c10::ArrayRef<double> point_cloud_range,
                                                            int64_t max_points_per_voxel,
                                                            int64_t max_voxels) {
  detail::check_shape(points, "voxelize", "points", 2, -1, 3, "[N, C >= 3] = (x, y, z, ...)");
  detail::check_floating(points, "voxelize", "points");
  TORCH_CHECK(max_points_per_voxel > 0,
              "stal3d::voxelize: max_points_per_voxel must be positive, got ", max_points_per_voxel);
  TORCH_CHECK(max_voxels > 0 && max_voxels <= std::numeric_limits<int32_t>::max(),
              "stal3d::voxelize: max_voxels must be in [1, 2^31), got ", max_voxels);
  const at::Tensor pts = points.contiguous();
  const std::array<int64_t, 3> grid = voxel_grid_size(voxel_size, point_cloud_range);
  const int64_t cells = grid[0] * grid[1] * grid[2];
  TORCH_CHECK(grid[0] < (int64_t(1) << 21) && grid[1] < (int64_t(1) << 21) && grid[2] < (int64_t(1) << 21),
              "stal3d::voxelize: grid ", grid[0], " x ", grid[1], " x ", grid[2],
              " is too large (at most 2^21 cells per axis)");
  TORCH_CHECK(max_points_per_voxel * std::min(max_voxels, std::max<int64_t>(points.size(0), 1)) <
                  std::numeric_limits<int32_t>::max(),
              "stal3d::voxelize: max_voxels x max_points_per_voxel must stay below 2^31");
  std::tuple<at::Tensor, at::Tensor, at::Tensor> result;
  AT_DISPATCH_FLOATING_TYPES(pts.scalar_type(), "voxelize", [&] {
    if (cells < static_cast<int64_t>(std::numeric_limits<uint32_t>::max())) {
      result = voxelize_impl<scalar_t, uint32_t>(pts, grid, voxel_size, point_cloud_range,
                                                 max_points_per_voxel, max_voxels);
    } else {
      result = voxelize_impl<scalar_t, uint64_t>(pts, grid, voxel_size, point_cloud_range,
                                                 max_points_per_voxel, max_voxels);
    }
  });
  return result;
}

at::Tensor mean_vfe_cpu(const at::Tensor& voxels, const at::Tensor& num_points) {
  detail::check_shape(voxels, "mean_vfe", "voxels", 3, -1, -1, "[V, P, C]");
  detail::check_floating(voxels, "mean_vfe", "voxels");
  detail::check_shape(num_points, "mean_vfe", "num_points", 1, -1, -1, "[V]");
  TORCH_CHECK(num_points.size(0) == voxels.size(0), "stal3d::mean_vfe: num_points has ",
              num_points.size(0), " entries but voxels has ", voxels.size(0), " voxels");
  TORCH_CHECK(num_points.scalar_type() == at::kInt || num_points.scalar_type() == at::kLong,
              "stal3d::mean_vfe: num_points must be int32 or int64, got ", num_points.scalar_type());
  const at::Tensor vox = voxels.contiguous();
  const at::Tensor cnt = num_points.to(at::kLong).contiguous();
  const int64_t v_count = vox.size(0), p = vox.size(1), c = vox.size(2);
  at::Tensor out = at::empty({v_count, c}, vox.options());
  AT_DISPATCH_FLOATING_TYPES(vox.scalar_type(), "mean_vfe", [&] {
    const scalar_t* in = vox.data_ptr<scalar_t>();
    const int64_t* k = cnt.data_ptr<int64_t>();
    scalar_t* o = out.data_ptr<scalar_t>();
    at::parallel_for(0, v_count, 2048, [&](int64_t begin, int64_t end) {
      for (int64_t v = begin; v < end; ++v) {
        const scalar_t* row = in + v * p * c;
        scalar_t* dst = o + v * c;
        for (int64_t j = 0; j < c; ++j) dst[j] = 0;
        for (int64_t s = 0; s < p; ++s)
          for (int64_t j = 0; j < c; ++j) dst[j] += row[s * c + j];
        const scalar_t inv = scalar_t(1) / static_cast<scalar_t>(std::max<int64_t>(k[v], 1));
        for (int64_t j = 0; j < c; ++j) dst[j] *= inv;
      }
    });
  });
  return out;
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) {
  m.impl("voxelize", &voxelize_cpu);
  m.impl("mean_vfe", &mean_vfe_cpu);
}

}  // namespace stal3d::ops
