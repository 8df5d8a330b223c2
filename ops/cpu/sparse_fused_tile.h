#pragma once
// Fused gather -> GEMM -> scatter-add of one kernel offset for float32 with Cout a multiple of 16
// (up to 128): dst[dst_rows[p]] += src[src_rows[p]] W over a run of pairs, R pairs at a time
// with their R x Cout accumulators in AVX-512 registers. Each step broadcasts one input channel of
// the R source rows straight from the feature table and multiplies it into one row of W (which
// stays in L1), so there is no gathered copy of the inputs and no GEMM output to scatter: on
// VoxelBackBone8x the copies and the scatter were about 40% of the layer time beside dnnl_sgemm.

#include <cstdint>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace stal3d::ops::detail {

// Calls tile(s, d) over the pairs [0, count) of one offset, R pairs at a time: s[r] is the source
// row src + src_rows[p + r] * stride (4-byte elements), d[r] the destination row of `cout` floats.
// A last partial group is padded with pairs that read row 0 and add into `spare` (cout floats).
template <int R, typename Src, typename Tile>
inline void for_each_row_group(const Src* src, int64_t stride, float* dst, int64_t cout, const int32_t* src_rows,
                               const int32_t* dst_rows, int64_t count, float* spare, Tile&& tile) {
  static_assert(sizeof(Src) == 4, "16 elements per 64-byte line");
  const Src* s[R];
  float* d[R];
  for (int64_t p = 0; p < count; p += R) {
    const int64_t n = count - p < R ? count - p : R;
    // The next group's rows, while this one computes: a tile runs longer than the out-of-order
    // window reaches, so without this each group waited for its rows to come from L2 or L3.
    if (p + 2 * R <= count) {
      for (int r = 0; r < R; ++r) {
        const Src* sn = src + static_cast<int64_t>(src_rows[p + R + r]) * stride;
        for (int64_t j = 0; j < stride; j += 16) __builtin_prefetch(sn + j);
        const float* dn = dst + static_cast<int64_t>(dst_rows[p + R + r]) * cout;
        for (int64_t j = 0; j < cout; j += 16) __builtin_prefetch(dn + j, 1);
      }
    }
    for (int r = 0; r < R; ++r) {
      s[r] = src + (r < n ? static_cast<int64_t>(src_rows[p + r]) * stride : 0);
      d[r] = r < n ? dst + static_cast<int64_t>(dst_rows[p + r]) * cout : spare;
    }
    tile(s, d);
  }
}

#if defined(__AVX512F__)
// Cout = 16 * kVectors; R pairs keep R * kVectors accumulators plus kVectors weight registers
// within the 32 zmm registers.
template <int kVectors>
struct FusedTileShape {
  static constexpr int kRows = kVectors == 1 ? 16 : kVectors == 2 ? 12 : kVectors == 4 ? 6 : 3;
};

template <int kVectors>
inline void fused_tile(const float* const* src, int64_t cin, const float* w, float* const* dst) {
  constexpr int R = FusedTileShape<kVectors>::kRows;
  constexpr int64_t cout = 16 * kVectors;
  __m512 acc[R][kVectors];
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < kVectors; ++v) acc[r][v] = _mm512_setzero_ps();
  for (int64_t j = 0; j < cin; ++j) {
    __m512 wj[kVectors];
    for (int v = 0; v < kVectors; ++v) wj[v] = _mm512_loadu_ps(w + j * cout + 16 * v);
    for (int r = 0; r < R; ++r) {
      const __m512 x = _mm512_set1_ps(src[r][j]);
      for (int v = 0; v < kVectors; ++v) acc[r][v] = _mm512_fmadd_ps(x, wj[v], acc[r][v]);
    }
  }
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < kVectors; ++v)
      _mm512_storeu_ps(dst[r] + 16 * v, _mm512_add_ps(_mm512_loadu_ps(dst[r] + 16 * v), acc[r][v]));
}

// The pairs [0, count) of one offset. A last partial group of R is padded with pairs that read row
// 0 and add into `spare` (Cout floats of scratch), so one instantiation serves every count.
template <int kVectors>
inline void fused_offset(const float* src, int64_t cin, const float* w, float* dst, const int32_t* src_rows,
                         const int32_t* dst_rows, int64_t count, float* spare) {
  for_each_row_group<FusedTileShape<kVectors>::kRows>(
      src, cin, dst, 16 * kVectors, src_rows, dst_rows, count, spare,
      [&](const float* const* s, float* const* d) { fused_tile<kVectors>(s, cin, w, d); });
}

// Dispatch on Cout; returns false when the shape has no fused kernel.
inline bool fused_offset_any(const float* src, int64_t cin, const float* w, float* dst, int64_t cout,
                             const int32_t* src_rows, const int32_t* dst_rows, int64_t count, float* spare) {
  switch (cout) {
    case 16: fused_offset<1>(src, cin, w, dst, src_rows, dst_rows, count, spare); return true;
    case 32: fused_offset<2>(src, cin, w, dst, src_rows, dst_rows, count, spare); return true;
    case 64: fused_offset<4>(src, cin, w, dst, src_rows, dst_rows, count, spare); return true;
    case 128: fused_offset<8>(src, cin, w, dst, src_rows, dst_rows, count, spare); return true;
    default: return false;
  }
}
// dW_k += sum over the pairs of x[src_rows[p]]^T dy[dst_rows[p]], Cout = 16 * kVectors, without
// gathered copies: blocks of kRows input channels x Cout accumulate in registers over chunks of
// pairs whose rows stay in L1 across the channel blocks.
template <int kVectors>
struct WeightGradShape {
  static constexpr int kRows = kVectors == 1 ? 16 : kVectors == 2 ? 8 : kVectors == 4 ? 4 : 2;
  static constexpr int64_t kChunk = 64;
};

template <int kVectors>
inline void fused_weight_grad(const float* x, int64_t cin, const float* dy, const int32_t* src_rows,
                              const int32_t* dst_rows, int64_t count, float* dw) {
  constexpr int R = WeightGradShape<kVectors>::kRows;
  constexpr int64_t cout = 16 * kVectors;
  for (int64_t p0 = 0; p0 < count; p0 += WeightGradShape<kVectors>::kChunk) {
    const int64_t p1 = count - p0 < WeightGradShape<kVectors>::kChunk ? count : p0 + WeightGradShape<kVectors>::kChunk;
    for (int64_t i0 = 0; i0 < cin; i0 += R) {
      __m512 acc[R][kVectors];
      for (int i = 0; i < R; ++i)
        for (int v = 0; v < kVectors; ++v) acc[i][v] = _mm512_loadu_ps(dw + (i0 + i) * cout + 16 * v);
      for (int64_t p = p0; p < p1; ++p) {
        // The first channel block brings the chunk's rows into L1; it also asks for the next
        // chunk's, as the forward tiles do.
        if (i0 == 0 && p + WeightGradShape<kVectors>::kChunk < count) {
          const int64_t q = p + WeightGradShape<kVectors>::kChunk;
          const float* xn = x + static_cast<int64_t>(src_rows[q]) * cin;
          for (int64_t j = 0; j < cin; j += 16) __builtin_prefetch(xn + j);
          const float* dn = dy + static_cast<int64_t>(dst_rows[q]) * cout;
          for (int64_t j = 0; j < cout; j += 16) __builtin_prefetch(dn + j);
        }
        const float* xr = x + static_cast<int64_t>(src_rows[p]) * cin + i0;
        const float* dr = dy + static_cast<int64_t>(dst_rows[p]) * cout;
        __m512 g[kVectors];
        for (int v = 0; v < kVectors; ++v) g[v] = _mm512_loadu_ps(dr + 16 * v);
        for (int i = 0; i < R; ++i) {
          const __m512 b = _mm512_set1_ps(xr[i]);
          for (int v = 0; v < kVectors; ++v) acc[i][v] = _mm512_fmadd_ps(b, g[v], acc[i][v]);
        }
      }
      for (int i = 0; i < R; ++i)
        for (int v = 0; v < kVectors; ++v) _mm512_storeu_ps(dw + (i0 + i) * cout + 16 * v, acc[i][v]);
    }
  }
}

template <int kVectors>
inline bool fused_weight_grad_if_blocked(const float* x, int64_t cin, const float* dy, const int32_t* src_rows,
                                         const int32_t* dst_rows, int64_t count, float* dw) {
  if (cin % WeightGradShape<kVectors>::kRows != 0) return false;
  fused_weight_grad<kVectors>(x, cin, dy, src_rows, dst_rows, count, dw);
  return true;
}

// Dispatch on Cout (Cin must be a multiple of the channel block); false when unsupported.
inline bool fused_weight_grad_any(const float* x, int64_t cin, const float* dy, int64_t cout, const int32_t* src_rows,
                                  const int32_t* dst_rows, int64_t count, float* dw) {
  switch (cout) {
    case 16: return fused_weight_grad_if_blocked<1>(x, cin, dy, src_rows, dst_rows, count, dw);
    case 32: return fused_weight_grad_if_blocked<2>(x, cin, dy, src_rows, dst_rows, count, dw);
    case 64: return fused_weight_grad_if_blocked<4>(x, cin, dy, src_rows, dst_rows, count, dw);
    case 128: return fused_weight_grad_if_blocked<8>(x, cin, dy, src_rows, dst_rows, count, dw);
    default: return false;
  }
}
#else
inline bool fused_weight_grad_any(const float*, int64_t, const float*, int64_t, const int32_t*, const int32_t*,
                                  int64_t, float*) {
  return false;
}
inline bool fused_offset_any(const float*, int64_t, const float*, float*, int64_t, const int32_t*,
                             const int32_t*, int64_t, float*) {
  return false;
}
#endif

}  // namespace stal3d::ops::detail
