#pragma once
// Pass 1 of stal3d::voxelize: the linear voxel key of every point of one chunk, and the chunk's
// in-range points dealt into per-partition lists (point index + key) in point order. A scalar
// version for any dtype and row width, and an AVX-512 one for the common float32 (x, y, z, i)
// rows: three float divisions per point are the whole cost of the scalar loop, and 16-wide they
// vanish. Both use the same arithmetic (points' dtype, IEEE division, floor), so a boundary point
// falls in the same cell either way and in the same cell as in the reference voxelizers.

#include <cmath>
#include <cstdint>
#include <limits>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace stal3d::ops::detail {

template <typename Key>
constexpr Key kOutsideKey = std::numeric_limits<Key>::max();

// The lists carry each linear key multiplied by an odd constant: a bijection modulo 2^32 (2^64)
// whose top bits are the point's table slot in pass 2, so that pass 2 does not hash (the multiply
// is 16 lanes wide here, and it sat on the path from a key to its probe there). The inverse maps
// back. The constants are chosen so that no key below kKeyLimit maps to kOutsideKey, the free
// slot: grids below 2^31 cells use 32-bit keys, the rest (below 2^63 cells) 64-bit ones.
template <typename Key>
struct KeyHash;
template <>
struct KeyHash<uint32_t> {
  static constexpr uint32_t kMultiplier = 0x9E3779B1u;  // 2^32 / golden ratio, odd
  static constexpr uint32_t kInverse = 0x0E8B2F51u;
  static constexpr uint64_t kKeyLimit = uint64_t(1) << 31;
};
template <>
struct KeyHash<uint64_t> {
  static constexpr uint64_t kMultiplier = 0x9E3779B97F4A7C17ull;  // 2^64 / golden ratio, made odd
  static constexpr uint64_t kInverse = 0x7FE3AED145C67BA7ull;
  static constexpr uint64_t kKeyLimit = uint64_t(1) << 63;
};
static_assert(uint32_t(KeyHash<uint32_t>::kMultiplier * KeyHash<uint32_t>::kInverse) == 1u);
static_assert(uint64_t(KeyHash<uint64_t>::kMultiplier * KeyHash<uint64_t>::kInverse) == 1u);
static_assert(uint32_t(kOutsideKey<uint32_t> * KeyHash<uint32_t>::kInverse) >= KeyHash<uint32_t>::kKeyLimit,
              "a 32-bit key below the limit hashes to the free-slot marker");
static_assert(uint64_t(kOutsideKey<uint64_t> * KeyHash<uint64_t>::kInverse) >= KeyHash<uint64_t>::kKeyLimit,
              "a 64-bit key below the limit hashes to the free-slot marker");

// The partition of a cell. Any function of the cell is correct (first-come order only matters
// within a cell, and the partitions' lists are merged by first appearance); this checkerboard
// splits a LiDAR frame evenly, which one-sided stripes did not (27k vs 36k points on KITTI).
template <typename Key>
inline uint32_t cell_partition(Key ix, Key iy, Key iz, uint32_t part_mask) {
  return static_cast<uint32_t>(ix + iy + iz) & part_mask;
}

template <typename T, typename Key>
struct KeyPassArgs {
  const T* points;
  int64_t stride;  // values per point row
  T x0, y0, z0, vx, vy, vz, gx, gy, gz;
  Key sy, sz;  // key = iz * sz + iy * sy + ix
  uint32_t part_mask;
};

// Points [begin, end): appends each in-range point to list `t` of its partition (index and hashed key,
// at out_index[t * list_stride + count[t]]). Returns whether a non-finite
// coordinate was seen.
template <typename T, typename Key>
bool key_pass_scalar(const KeyPassArgs<T, Key>& a, int64_t begin, int64_t end, int32_t* out_index,
                     Key* out_key, int64_t list_stride, int64_t* count) {
  bool bad = false;
  for (int64_t i = begin; i < end; ++i) {
    const T* p = a.points + i * a.stride;
    const T fx = std::floor((p[0] - a.x0) / a.vx);
    const T fy = std::floor((p[1] - a.y0) / a.vy);
    const T fz = std::floor((p[2] - a.z0) / a.vz);
    bad |= !(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]));
    if (!(fx >= 0 && fx < a.gx && fy >= 0 && fy < a.gy && fz >= 0 && fz < a.gz)) continue;
    const Key ix = static_cast<Key>(fx), iy = static_cast<Key>(fy), iz = static_cast<Key>(fz);
    const uint32_t t = cell_partition<Key>(ix, iy, iz, a.part_mask);
    const int64_t at = t * list_stride + count[t]++;
    out_index[at] = static_cast<int32_t>(i);
    out_key[at] = static_cast<Key>((iz * a.sz + iy * a.sy + ix) * KeyHash<Key>::kMultiplier);
  }
  return bad;
}

#if defined(__AVX512F__)
// GCC 12's own intrinsics (_mm512_cvttps_epi32, _mm512_roundscale_ps) start from an undefined
// register and trip -Wmaybe-uninitialized at -O3.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// float32 rows of 4 values, 32-bit keys. The lists need 16 entries of slack past their end: the
// compressed vectors are stored whole and the next store overwrites the unused lanes.
inline bool key_pass_avx512(const KeyPassArgs<float, uint32_t>& a, int64_t begin, int64_t end,
                            int32_t* out_index, uint32_t* out_key, int64_t list_stride, int64_t* count) {
  const __m512 x0 = _mm512_set1_ps(a.x0), y0 = _mm512_set1_ps(a.y0), z0 = _mm512_set1_ps(a.z0);
  const __m512 vx = _mm512_set1_ps(a.vx), vy = _mm512_set1_ps(a.vy), vz = _mm512_set1_ps(a.vz);
  const __m512 gx = _mm512_set1_ps(a.gx), gy = _mm512_set1_ps(a.gy), gz = _mm512_set1_ps(a.gz);
  const __m512 zero = _mm512_setzero_ps();
  const __m512i sy = _mm512_set1_epi32(static_cast<int32_t>(a.sy));
  const __m512i sz = _mm512_set1_epi32(static_cast<int32_t>(a.sz));
  const __m512i mask = _mm512_set1_epi32(static_cast<int32_t>(a.part_mask));
  const __m512i hash = _mm512_set1_epi32(static_cast<int32_t>(KeyHash<uint32_t>::kMultiplier));
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  // De-interleave 16 rows (x, y, z, i): first x|y and z|i of 8 rows per register pair, then the
  // halves of two such pairs into one register per coordinate.
  const __m512i pick_even = _mm512_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28, 1, 5, 9, 13, 17, 21, 25, 29);
  const __m512i pick_odd = _mm512_setr_epi32(2, 6, 10, 14, 18, 22, 26, 30, 3, 7, 11, 15, 19, 23, 27, 31);
  const __m512i low_halves = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23);
  const __m512i high_halves = _mm512_setr_epi32(8, 9, 10, 11, 12, 13, 14, 15, 24, 25, 26, 27, 28, 29, 30, 31);
  __mmask16 bad = 0;
  const int parts = static_cast<int>(a.part_mask) + 1;
  int64_t i = begin;
  for (; i + 16 <= end; i += 16) {
    const float* p = a.points + i * 4;
    const __m512 r0 = _mm512_loadu_ps(p), r1 = _mm512_loadu_ps(p + 16), r2 = _mm512_loadu_ps(p + 32),
                 r3 = _mm512_loadu_ps(p + 48);
    const __m512 xy01 = _mm512_permutex2var_ps(r0, pick_even, r1);
    const __m512 xy23 = _mm512_permutex2var_ps(r2, pick_even, r3);
    const __m512 zi01 = _mm512_permutex2var_ps(r0, pick_odd, r1);
    const __m512 zi23 = _mm512_permutex2var_ps(r2, pick_odd, r3);
    const __m512 x = _mm512_permutex2var_ps(xy01, low_halves, xy23);
    const __m512 y = _mm512_permutex2var_ps(xy01, high_halves, xy23);
    const __m512 z = _mm512_permutex2var_ps(zi01, low_halves, zi23);
    const __m512 fx = _mm512_roundscale_ps(_mm512_div_ps(_mm512_sub_ps(x, x0), vx), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    const __m512 fy = _mm512_roundscale_ps(_mm512_div_ps(_mm512_sub_ps(y, y0), vy), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    const __m512 fz = _mm512_roundscale_ps(_mm512_div_ps(_mm512_sub_ps(z, z0), vz), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    // x - x is 0 exactly for finite x and NaN otherwise.
    bad |= _mm512_cmp_ps_mask(_mm512_sub_ps(x, x), zero, _CMP_NEQ_UQ) |
           _mm512_cmp_ps_mask(_mm512_sub_ps(y, y), zero, _CMP_NEQ_UQ) |
           _mm512_cmp_ps_mask(_mm512_sub_ps(z, z), zero, _CMP_NEQ_UQ);
    // Ordered compares: a NaN lane is outside, as in the scalar pass.
    const __mmask16 inside = _mm512_cmp_ps_mask(fx, zero, _CMP_GE_OQ) & _mm512_cmp_ps_mask(fx, gx, _CMP_LT_OQ) &
                             _mm512_cmp_ps_mask(fy, zero, _CMP_GE_OQ) & _mm512_cmp_ps_mask(fy, gy, _CMP_LT_OQ) &
                             _mm512_cmp_ps_mask(fz, zero, _CMP_GE_OQ) & _mm512_cmp_ps_mask(fz, gz, _CMP_LT_OQ);
    if (!inside) continue;
    const __m512i ix = _mm512_cvttps_epi32(fx), iy = _mm512_cvttps_epi32(fy), iz = _mm512_cvttps_epi32(fz);
    const __m512i linear =
        _mm512_add_epi32(_mm512_add_epi32(_mm512_mullo_epi32(iz, sz), _mm512_mullo_epi32(iy, sy)), ix);
    const __m512i key = _mm512_mullo_epi32(linear, hash);
    // cell_partition, 16 lanes at a time.
    const __m512i part = _mm512_and_si512(_mm512_add_epi32(_mm512_add_epi32(ix, iy), iz), mask);
    const __m512i index = _mm512_add_epi32(_mm512_set1_epi32(static_cast<int32_t>(i)), lane);
    for (int t = 0; t < parts; ++t) {
      const __mmask16 mine = inside & _mm512_cmpeq_epi32_mask(part, _mm512_set1_epi32(t));
      const int64_t at = t * list_stride + count[t];
      // Compress in registers and store whole: the memory form of vpcompressd is microcoded on
      // some x86 cores.
      _mm512_storeu_si512(out_key + at, _mm512_maskz_compress_epi32(mine, key));
      _mm512_storeu_si512(out_index + at, _mm512_maskz_compress_epi32(mine, index));
      count[t] += __builtin_popcount(static_cast<unsigned>(mine));
    }
  }
  const bool tail_bad = key_pass_scalar<float, uint32_t>(a, i, end, out_index, out_key, list_stride, count);
  return bad != 0 || tail_bad;
}
#pragma GCC diagnostic pop
#endif

}  // namespace stal3d::ops::detail
