// CPU kernels of stal3d::voxelize and stal3d::mean_vfe.
//
// Voxelize runs in passes, each parallel: (1) per-point voxel keys, the in-range points dealt
// into per-partition lists of cells (voxel_key_pass.h); (2) first-come voxel ids and slots, one
// thread per partition (each partition sees its points in array order, which is all the
// semantics depend on), one table probe per run of consecutive points in the same cell
// (voxel_runs.h), with a bitmap of the points that open a voxel; (3) prefix counts of
// those bitmaps, which give every voxel its output row (the rank of its first point); (4) the
// rows in order: coordinates, count, the accepted points and zeros in the empty slots. Pass 2
// uses open-addressing tables sized to the number of points (cache-resident for a LiDAR frame)
// instead of a dense grid: a dense KITTI grid has 90M cells and a fresh one costs over a second
// of page faults on this class of machine. Tables, lists and scratch live in thread-local
// workspaces that are reset sparsely after each call, so steady-state calls allocate nothing but
// their outputs.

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
#include "ops/cpu/chunk_range.h"
#include "ops/cpu/voxel_key_pass.h"
#include "ops/cpu/voxel_runs.h"

#if defined(__SSE2__)
#include <immintrin.h>
#endif
#include "stal3d/ops/voxelize.h"

namespace stal3d::ops {
namespace {

// Hashed linear voxel key ((z * gy + y) * gx + x times an odd constant, voxel_key_pass.h); 32 bits
// whenever the grid has fewer than 2^31 cells (KITTI's 90M do), which halves the table and keeps it
// cache-resident.
template <typename Key>
struct Slot {
  Key key;
  int32_t voxel;
};

// A voxel of one partition. Its first point is its first member, so no separate field.
template <typename Key>
struct VoxelEntry {
  Key key;
  // Its table slot while the points are assigned (for the sparse reset), then the number of points
  // accepted, so that the rows pass reads one entry per voxel.
  uint32_t slot_or_count;
};

// One partition of the cells: its own open-addressing table and its voxels in order of first
// appearance (within the partition), each with the indices of its accepted points.
template <typename Key>
struct Partition {
  std::vector<Slot<Key>> table;      // capacity a power of 2, key kOutsideKey = free
  std::vector<VoxelEntry<Key>> voxels;
  std::vector<int32_t> counts;       // per local voxel: points accepted
  std::vector<int32_t> members;      // per local voxel: max_points point indices
  std::vector<uint64_t> opens;       // bit i: point i opens a voxel of this partition
  std::vector<int64_t> opened_before;  // per word of `opens`: voxels opened by the points before
  std::vector<int32_t> run_starts;   // scratch: where the runs of one list start
  int64_t num_voxels = 0;
  int64_t num_points = 0;            // in-range points that fall in this partition
};

// The points are cut into chunks; chunk k's in-range points of partition t form the list at
// (t * num_chunks + k) * list_capacity, in point order. Pass 2 walks a partition's lists chunk by
// chunk, which is its points in array order, without scanning the others' points.
template <typename Key>
struct VoxelizeWorkspace {
  std::vector<int32_t> list_index;   // point index
  std::vector<Key> list_key;         // its voxel key
  std::vector<int64_t> list_count;   // per (partition, chunk): entries
  std::vector<uint64_t> open_words;  // per 64 points: the or of the partitions' bitmaps
  std::vector<int64_t> open_before;  // per 64 points: voxels opened by the points before
  std::vector<Partition<Key>> parts;
};

template <typename Key>
VoxelizeWorkspace<Key>& workspace() {
  thread_local VoxelizeWorkspace<Key> ws;
  return ws;
}

template <typename T>
void grow(std::vector<T>& v, int64_t size) {
  if (static_cast<int64_t>(v.size()) < size) v.resize(size);
}

// The table slot of a hashed key (voxel_key_pass.h): its top bits.
template <typename Key>
inline uint32_t hash_slot(Key hashed, int shift) {
  return static_cast<uint32_t>(hashed >> shift);
}

// How far ahead pass 2 prefetches table slots: the probes are random over a table larger than L1,
// and an insert that waits on its probe stalls the whole loop.
constexpr int64_t kPrefetchDistance = 16;

// Points per chunk of the parallel passes; a multiple of 64 (a word of the first-point bitmaps).
constexpr int64_t kChunk = 8192;

// First-come voxel assignment restricted to one partition. The semantics only depend on the order
// of points within a voxel and on the order of first appearances, both preserved here; the
// output rows and the max_voxels cap are applied afterwards from the partitions' bitmaps.
template <typename Key>
void assign_partition(VoxelizeWorkspace<Key>& ws, int t, int64_t num_chunks, int64_t list_capacity,
                      int32_t cap_points, int64_t opens_words) {
  Partition<Key>& part = ws.parts[t];
  const int64_t expected = std::max<int64_t>(1, part.num_points);
  // Load factor at most 1/4: probe chains, and the mispredicted branches they cost, stay short
  // (measured 1.5x faster than load 1/2 on a KITTI frame).
  int bits = 8;
  // At most 2^31 slots: more than there can be voxels (fewer than 2^31 points), so a free slot
  // always remains.
  while ((int64_t(1) << bits) < 4 * expected && bits < 31) ++bits;
  const int64_t capacity = int64_t(1) << bits;
  if (static_cast<int64_t>(part.table.size()) < capacity)
    part.table.assign(capacity, {detail::kOutsideKey<Key>, 0});
  grow(part.voxels, expected + 1);  // + the entry that hits write
  grow(part.counts, expected);
  grow(part.members, expected * cap_points);
  grow(part.opens, opens_words + 1);  // + the word the final flush writes when there are no points
  grow(part.run_starts, list_capacity + 1);
  // A larger table from an earlier call is used with this call's mask: only its first `capacity`
  // slots are touched, and they are reset below.
  const uint32_t mask = static_cast<uint32_t>(capacity - 1);
  const int shift = 8 * static_cast<int>(sizeof(Key)) - bits;
  Slot<Key>* table = part.table.data();
  VoxelEntry<Key>* voxels = part.voxels.data();
  int32_t* counts = part.counts.data();
  const int32_t spare_voxel = static_cast<int32_t>(expected);
  int32_t* members = part.members.data();
  // Which points open a voxel, as a bitmap over the point indices, whose popcounts give the output
  // rows. The list is in point order, so a word is complete when the next point is past it.
  uint64_t* opens = part.opens.data();
  std::fill(opens, opens + opens_words, uint64_t(0));
  int64_t word = 0;
  uint64_t word_bits = 0;
  int64_t num = 0;
  for (int64_t k = 0; k < num_chunks; ++k) {
    const int64_t list = t * num_chunks + k;
    const int64_t offset = list * list_capacity;
    const int64_t count = ws.list_count[list];
    const Key* key = ws.list_key.data() + offset;
    const int32_t* index = ws.list_index.data() + offset;
    // A LiDAR frame puts 3 in 10 points in the cell of the point before them (in the partition's
    // order), almost every repeat of a cell: one probe per run does 30 % fewer probes, and the next
    // probe no longer reads the slot and count that the previous one is still writing.
    int32_t* starts = part.run_starts.data();
    const int64_t runs = detail::run_starts(key, count, starts);
    for (int64_t r = 0; r < runs; ++r) {
      if (r + kPrefetchDistance < runs)
        __builtin_prefetch(&table[hash_slot(key[starts[r + kPrefetchDistance]], shift)], 1);
      const int64_t j = starts[r];
      const int32_t length = starts[r + 1] - starts[r];
      const Key kj = key[j];
      uint32_t slot = hash_slot(kj, shift);
      Slot<Key> s = table[slot];
      // One branch, almost never taken at load 1/4: a collision.
      while ((s.key != kj) & (s.key != detail::kOutsideKey<Key>)) {
        slot = (slot + 1) & mask;
        s = table[slot];
      }
      // Hit or new voxel is a coin flip for LiDAR data, so it is resolved with masks, not branches
      // (the compiler turned plain selects into one); re-writing an existing voxel's slot with the
      // same values is harmless, and a hit writes its entry to a spare one instead of a random line.
      const int32_t is_new = s.key != kj;
      const int32_t new_mask = -is_new;
      const int32_t v = (s.voxel & ~new_mask) | (static_cast<int32_t>(num) & new_mask);
      table[slot] = {kj, v};
      // The count of a hit voxel is the one random load left here: it is kept apart from the
      // entries (4 bytes instead of 12 per voxel) so that it stays in cache.
      const int32_t accepted = counts[v] & ~new_mask;
      const int32_t take = std::min(length, cap_points - accepted);
      counts[v] = accepted + take;
      voxels[(static_cast<int32_t>(num) & new_mask) | (spare_voxel & ~new_mask)] = {kj, slot};
      detail::copy_run_members(index + j, take, members + static_cast<int64_t>(v) * cap_points + accepted,
                               cap_points);
      num += is_new;
    }
  }
  // The first members are in point order, so the bitmap fills word by word.
  for (int64_t v = 0; v < num; ++v) {
    const int64_t i = members[v * cap_points];
    if ((i >> 6) != word) {
      opens[word] = word_bits;
      word = i >> 6;
      word_bits = 0;
    }
    word_bits |= uint64_t(1) << (i & 63);
  }
  opens[word] = word_bits;
  for (int64_t v = 0; v < num; ++v) {
    table[voxels[v].slot_or_count].key = detail::kOutsideKey<Key>;
    voxels[v].slot_or_count = static_cast<uint32_t>(counts[v]);
  }
  part.num_voxels = num;
}

// A voxel's output row is the rank of its first point among the points that open a voxel, which
// are the set bits of the partitions' (disjoint) bitmaps; with the prefix counts of the or-ed words
// it is one popcount. Ranks grow with the local voxel id, so the voxels of rows [lo, hi) are one
// run per partition, whose start the per-word prefix counts give directly: each thread derives the
// sources of its own rows and shares no written line with the others (scattering the ranks into
// one array false-shared, a bit-by-bit merge of the partitions' orders was a serial chain of 5 ns
// per row, and bisecting over the voxels a chain of cache misses per block).
template <typename Key>
void row_sources(const VoxelizeWorkspace<Key>& ws, int parts, int64_t max_points, int64_t words, int64_t lo,
                 int64_t hi, uint64_t* out) {
  if (parts == 1) {  // one partition holds its voxels in first-appearance order already
    for (int64_t g = lo; g < hi; ++g) out[g - lo] = static_cast<uint64_t>(g);
    return;
  }
  const uint64_t* open_words = ws.open_words.data();
  const int64_t* before = ws.open_before.data();
  // The word holding row lo's first point: the last one with fewer rows before it than lo.
  const int64_t w = std::upper_bound(before, before + words, lo) - before - 1;
  uint64_t rest = open_words[w];
  for (int64_t k = lo - before[w]; k > 0; --k) rest &= rest - 1;
  const uint64_t below = (rest & (~rest + 1)) - 1;  // the bits before row lo's first point
  for (int t = 0; t < parts; ++t) {
    const Partition<Key>& part = ws.parts[t];
    const int32_t* members = part.members.data();
    const uint64_t tag = static_cast<uint64_t>(t) << 32;
    for (int64_t v = part.opened_before[w] + __builtin_popcountll(part.opens[w] & below); v < part.num_voxels; ++v) {
      const int64_t i = members[v * max_points];
      const int64_t r = before[i >> 6] + __builtin_popcountll(open_words[i >> 6] & ((uint64_t(1) << (i & 63)) - 1));
      if (r >= hi) break;
      out[r - lo] = tag | static_cast<uint64_t>(v);
    }
  }
}

// Writes output rows [lo, hi) (row g from source[g - lo], (partition << 32) | local voxel): the
// per-row work is a handful of instructions, so the coordinates are decoded in a separate loop
// that vectorizes, and (x, y, z, i) float rows are copied 16 bytes at a time. No software prefetch
// of the points: the rows' first points come in array order, which the hardware prefetcher
// follows, and prefetching 8 rows ahead (a chain of three loads per row) made this pass 6-20 %
// slower.
template <typename T, typename Key>
struct RowWriter {
  static constexpr int64_t kBlock = 512;
  const T* points;
  int64_t c, max_points, sz, sy;
  T* out;
  bool aligned;  // out is 16-byte aligned (always, from the CPU allocator)
  int32_t* coords;
  int32_t* counts;
  std::array<const VoxelEntry<Key>*, 8> voxels{};
  std::array<const int32_t*, 8> members{};

  void write(const uint64_t* source, int64_t lo, int64_t hi) const {
    int64_t keys[kBlock];
    const int64_t row_values = max_points * c;
    for (int64_t g = lo; g < hi; ++g) {
      const uint64_t from = source[g - lo];
      const int64_t v = static_cast<int64_t>(from & 0xffffffffu);
      const VoxelEntry<Key>& e = voxels[from >> 32][v];
      const int32_t* member = members[from >> 32] + v * max_points;
      const int32_t filled = static_cast<int32_t>(e.slot_or_count);
      keys[g - lo] = static_cast<int64_t>(static_cast<Key>(e.key * detail::KeyHash<Key>::kInverse));
      counts[g] = filled;
      T* row = out + g * row_values;
      if constexpr (std::is_same_v<T, float>) {
        if (c == 4 && aligned) {
#if defined(__SSE2__)
          // Streaming stores: the output is written once and not read back here, and without them
          // every line is first read from memory (a slot is 16 bytes and the tensor 64-byte aligned,
          // so every slot is aligned).
          for (int64_t m = 0; m < filled; ++m)
            _mm_stream_ps(row + 4 * m, _mm_loadu_ps(points + 4 * static_cast<int64_t>(member[m])));
          for (int64_t m = filled; m < max_points; ++m) _mm_stream_ps(row + 4 * m, _mm_setzero_ps());
#else
          for (int64_t m = 0; m < filled; ++m) std::memcpy(row + 4 * m, points + 4 * static_cast<int64_t>(member[m]), 16);
          const float zeros[4] = {0, 0, 0, 0};
          for (int64_t m = filled; m < max_points; ++m) std::memcpy(row + 4 * m, zeros, 16);
#endif
          continue;
        }
      }
      for (int64_t m = 0; m < filled; ++m) {
        const T* p = points + static_cast<int64_t>(member[m]) * c;
        for (int64_t j = 0; j < c; ++j) row[m * c + j] = p[j];
      }
      for (int64_t j = filled * c; j < row_values; ++j) row[j] = T(0);
    }
    // Integer division does not vectorize; a double reciprocal with a remainder fix-up does, and is
    // exact for keys below 2^53.
    const double inv_sz = 1.0 / static_cast<double>(sz), inv_sy = 1.0 / static_cast<double>(sy);
    const int64_t dz = sz, dy = sy;
    int32_t* co = coords + 3 * lo;
    for (int64_t r = 0; r < hi - lo; ++r) {
      const int64_t k = keys[r];
      int64_t z = static_cast<int64_t>(static_cast<double>(k) * inv_sz);
      int64_t rem = k - z * dz;
      z += (rem >= dz) - (rem < 0);
      rem = k - z * dz;
      int64_t y = static_cast<int64_t>(static_cast<double>(rem) * inv_sy);
      int64_t x = rem - y * dy;
      y += (x >= dy) - (x < 0);
      x = rem - y * dy;
      co[3 * r + 0] = static_cast<int32_t>(z);
      co[3 * r + 1] = static_cast<int32_t>(y);
      co[3 * r + 2] = static_cast<int32_t>(x);
    }
  }
};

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
  // A power of two of partitions (at most 8), so the partition of a cell is a mask; small clouds
  // are not worth a second thread.
  const int64_t wanted = std::clamp<int64_t>(n / 8192, 1, std::min(at::get_num_threads(), 8));
  int parts = 1;
  while (parts * 2 <= wanted) parts *= 2;
  grow(ws.parts, parts);
  const int64_t num_chunks = std::max<int64_t>(1, (n + kChunk - 1) / kChunk);
  // + 16: the vector key pass stores 16 entries at a time, and a run's members are read 8 at a time.
  const int64_t list_capacity = kChunk + 16;
  const int64_t lists = parts * num_chunks;
  grow(ws.list_index, lists * list_capacity);
  grow(ws.list_key, lists * list_capacity);
  grow(ws.list_count, lists);

  // Pass 1: keys and per-partition lists, chunks in parallel. Arithmetic in the points' dtype, as
  // the reference voxelizers do, so boundary points fall in the same cell.
  detail::KeyPassArgs<T, Key> args{pts,
                                   c,
                                   static_cast<T>(range[0]),
                                   static_cast<T>(range[1]),
                                   static_cast<T>(range[2]),
                                   static_cast<T>(voxel_size[0]),
                                   static_cast<T>(voxel_size[1]),
                                   static_cast<T>(voxel_size[2]),
                                   static_cast<T>(grid[0]),
                                   static_cast<T>(grid[1]),
                                   static_cast<T>(grid[2]),
                                   static_cast<Key>(grid[0]),
                                   static_cast<Key>(grid[0] * grid[1]),
                                   static_cast<uint32_t>(parts - 1)};
  std::atomic<bool> non_finite{false};
  // Shared by stealing, a chunk at a time: when one core of the VM runs slower, an even split of
  // the chunks waits for it.
  const int64_t key_threads = std::min<int64_t>(at::get_num_threads(), num_chunks);
  detail::parallel_with_stealing(num_chunks, key_threads, (num_chunks + key_threads - 1) / key_threads,
                                 [&](int64_t begin, int64_t end) {
    for (int64_t k = begin; k < end; ++k) {
      int64_t count[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      int32_t* index = ws.list_index.data() + k * list_capacity;
      Key* key = ws.list_key.data() + k * list_capacity;
      const int64_t stride = num_chunks * list_capacity;
      const int64_t lo = k * kChunk, hi = std::min(n, lo + kChunk);
      bool bad;
#if defined(__AVX512F__)
      if constexpr (std::is_same_v<T, float> && std::is_same_v<Key, uint32_t>) {
        bad = c == 4 ? detail::key_pass_avx512(args, lo, hi, index, key, stride, count)
                     : detail::key_pass_scalar(args, lo, hi, index, key, stride, count);
      } else
#endif
      {
        bad = detail::key_pass_scalar(args, lo, hi, index, key, stride, count);
      }
      for (int t = 0; t < parts; ++t) ws.list_count[t * num_chunks + k] = count[t];
      if (bad) non_finite = true;
    }
  });
  if (non_finite.load()) {
    for (int64_t i = 0; i < n; ++i) {
      const T* p = pts + i * c;
      TORCH_CHECK(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]),
                  "stal3d::voxelize: points must have finite x, y, z, got a NaN or Inf in row ", i);
    }
  }

  // Pass 2: first-come voxels per partition, one thread each.
  for (int t = 0; t < parts; ++t) {
    int64_t total = 0;
    for (int64_t k = 0; k < num_chunks; ++k) total += ws.list_count[t * num_chunks + k];
    ws.parts[t].num_points = total;
  }
  at::parallel_for(0, parts, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t)
      assign_partition<Key>(ws, static_cast<int>(t), num_chunks, list_capacity, static_cast<int32_t>(max_points),
                            (n + 63) / 64);
  });

  // Output rows follow first appearance: the prefix counts of the points that open a voxel, from
  // which the rows pass finds each row's voxel (row_sources).
  int64_t total_voxels = 0;
  for (int t = 0; t < parts; ++t) total_voxels += ws.parts[t].num_voxels;
  const int64_t num_voxels = std::min(total_voxels, max_voxels);
  const int64_t words = (n + 63) / 64;
  if (parts > 1) {
    grow(ws.open_words, words);
    grow(ws.open_before, words);
    for (int t = 0; t < parts; ++t) grow(ws.parts[t].opened_before, words);
    int64_t opened = 0;
    std::array<int64_t, 8> opened_in{};
    for (int64_t w = 0; w < words; ++w) {
      uint64_t u = 0;
      for (int t = 0; t < parts; ++t) {
        const uint64_t mine = ws.parts[t].opens[w];
        ws.parts[t].opened_before[w] = opened_in[t];
        opened_in[t] += __builtin_popcountll(mine);
        u |= mine;
      }
      ws.open_words[w] = u;
      ws.open_before[w] = opened;
      opened += __builtin_popcountll(u);
    }
  }

  // Rows in order, in parallel: coordinates, count, the members, zeros in the empty slots; every
  // output byte is written once and in sequence (a zeroed tensor would be written twice).
  at::Tensor voxels = at::empty({num_voxels, max_points, c}, points.options());
  at::Tensor coords = at::empty({num_voxels, 3}, points.options().dtype(at::kInt));
  at::Tensor num_points = at::empty({num_voxels}, points.options().dtype(at::kInt));
  RowWriter<T, Key> writer{pts, c, max_points, static_cast<int64_t>(args.sz), static_cast<int64_t>(args.sy),
                           voxels.data_ptr<T>(), reinterpret_cast<uintptr_t>(voxels.data_ptr<T>()) % 16 == 0,
                           coords.data_ptr<int32_t>(), num_points.data_ptr<int32_t>()};
  for (int t = 0; t < parts; ++t) {
    writer.voxels[t] = ws.parts[t].voxels.data();
    writer.members[t] = ws.parts[t].members.data();
  }
  constexpr int64_t kBlock = RowWriter<T, Key>::kBlock;
  // Each thread its own contiguous share of rows first (chunk_range.h): rows differ in cost, and
  // the cores of a VM in speed. 12 chunks each: the late rows of a KITTI frame (fuller voxels)
  // cost 1.5x the early ones, and with 4 the thread on the last chunk finished 70 us after the
  // other.
  const int64_t threads = std::max<int64_t>(1, std::min<int64_t>(at::get_num_threads(), num_voxels / 4096));
  detail::parallel_with_stealing(num_voxels, threads, /*chunks_per_thread=*/12, [&](int64_t begin, int64_t end) {
    uint64_t source[kBlock];
    for (int64_t lo = begin; lo < end; lo += kBlock) {
      const int64_t hi = std::min(end, lo + kBlock);
      row_sources<Key>(ws, parts, max_points, words, lo, hi, source);
      writer.write(source, lo, hi);
    }
#if defined(__SSE2__)
    _mm_sfence();  // the streaming stores are visible before the join
#endif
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
  TORCH_CHECK(points.size(0) < std::numeric_limits<int32_t>::max(),
              "stal3d::voxelize: at most 2^31 - 1 points, got ", points.size(0));
  TORCH_CHECK(max_points_per_voxel * std::min(max_voxels, std::max<int64_t>(points.size(0), 1)) <
                  std::numeric_limits<int32_t>::max(),
              "stal3d::voxelize: max_voxels x max_points_per_voxel must stay below 2^31");
  std::tuple<at::Tensor, at::Tensor, at::Tensor> result;
  AT_DISPATCH_FLOATING_TYPES(pts.scalar_type(), "voxelize", [&] {
    if (static_cast<uint64_t>(cells) < detail::KeyHash<uint32_t>::kKeyLimit) {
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
