#pragma once
// Runs for pass 2 of stal3d::voxelize: a partition's list holds its points in array order, and
// consecutive points of a LiDAR scan often fall in one cell, so the assignment probes the table
// once per run of equal keys and accepts the run's first points together.

#include <cstdint>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace stal3d::ops::detail {

// Writes where the runs of equal consecutive keys in key[0, count) start to starts[0, runs) and
// count to starts[runs]; returns runs. `starts` needs room for count + 17 entries (the vector
// loop stores 16 at a time).
template <typename Key>
int64_t run_starts(const Key* key, int64_t count, int32_t* starts) {
  if (count <= 0) {
    starts[0] = 0;
    return 0;
  }
  int64_t runs = 0;
  starts[runs++] = 0;
  int64_t j = 1;
#if defined(__AVX512F__)
  if constexpr (sizeof(Key) == 4) {
    const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    for (; j + 16 <= count; j += 16) {
      const __m512i here = _mm512_loadu_si512(key + j), before = _mm512_loadu_si512(key + j - 1);
      const __mmask16 start = _mm512_cmpneq_epi32_mask(here, before);
      const __m512i at = _mm512_add_epi32(lane, _mm512_set1_epi32(static_cast<int32_t>(j)));
      // Compressed in registers and stored whole (the memory form is microcoded on some cores);
      // the next store overwrites the unused lanes.
      _mm512_storeu_si512(starts + runs, _mm512_maskz_compress_epi32(start, at));
      runs += __builtin_popcount(static_cast<unsigned>(start));
    }
  }
#endif
  for (; j < count; ++j) {
    starts[runs] = static_cast<int32_t>(j);
    runs += key[j] != key[j - 1];
  }
  starts[runs] = static_cast<int32_t>(count);
  return runs;
}

// Copies the first `take` (0 <= take <= cap) point indices of a run into a voxel's member slots.
// Up to 8 slots per voxel (KITTI and most configs use 5) this is one masked store, which keeps the
// assignment loop free of a branch on the run length; `from` must be readable for 8 entries.
inline void copy_run_members(const int32_t* from, int32_t take, int32_t* to, int32_t cap) {
#if defined(__AVX512F__) && defined(__AVX512VL__)
  if (cap <= 8) {
    const __m256i indices = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(from));
    _mm256_mask_storeu_epi32(to, static_cast<__mmask8>((1u << take) - 1), indices);
    return;
  }
#else
  (void)cap;
#endif
  for (int32_t m = 0; m < take; ++m) to[m] = from[m];
}

}  // namespace stal3d::ops::detail
