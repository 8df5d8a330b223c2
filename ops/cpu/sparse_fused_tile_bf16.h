#pragma once
// BF16 forms of the fused sparse-convolution tiles (sparse_fused_tile.h) on AVX512-BF16: products
// of BF16-rounded inputs and weights, sums in FP32 registers and FP32 destinations. vdpbf16ps
// multiplies 32 BF16 pairs per instruction where vfmadd231ps does 16 FP32 products, and the
// BF16 tables halve the bytes the gathers read.
//
// Layouts. A BF16 feature table holds C channels per row as C / 2 32-bit words, word q being
// channels (2q, 2q + 1); C must be even. A packed weight of one offset is [C_in / 2][C_out][2]: for
// input pair q and output o, the BF16 pair (W[2q][o], W[2q + 1][o]), so one 64-byte load gives the
// 16 outputs of a vector for both channels of a pair and lines up with one broadcast input word.
//
// Compiled for AVX512-BF16 whatever the build's -march (function target attributes): the caller
// checks cpu_has_avx512_bf16() before it calls any of them.

#include <cstdint>

#include "ops/cpu/sparse_fused_tile.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define STAL3D_HAS_BF16_TILES 1
#define STAL3D_BF16_TARGET __attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16")))
#else
#define STAL3D_HAS_BF16_TILES 0
#endif

namespace stal3d::ops::detail {

// Pairs per chunk of the BF16 weight gradient (its buffers hold half as many two-pair words).
constexpr int64_t kBf16WeightGradChunk = 64;

#if STAL3D_HAS_BF16_TILES

// GCC 12's _mm512_cvtepu16_epi32 starts from a deliberately undefined register, which
// -Wmaybe-uninitialized reports wherever it is inlined.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

// n floats -> n BF16 values (round to nearest even).
STAL3D_BF16_TARGET inline void convert_to_bf16(const float* s, uint16_t* d, int64_t n) {
  int64_t i = 0;
  for (; i + 32 <= n; i += 32) {
    const __m512bh v = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(s + i + 16), _mm512_loadu_ps(s + i));
    _mm512_storeu_si512(d + i, (__m512i)v);
  }
  for (; i < n; i += 16) {
    const __mmask16 m = n - i >= 16 ? __mmask16(0xffff) : __mmask16((1u << (n - i)) - 1);
    const __m256bh v = _mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, s + i));
    _mm256_mask_storeu_epi16(d + i, m, (__m256i)v);
  }
}

// Cout = 16 * kVectors; the same register budget as the FP32 tiles.
template <int kVectors>
struct Bf16TileShape {
  static constexpr int kRows = kVectors == 1 ? 16 : kVectors == 2 ? 12 : kVectors == 4 ? 6 : 3;
};

// dst[r] += src[r] W for R rows; src rows are BF16 words (`pairs` per row), w one packed offset.
template <int kVectors>
STAL3D_BF16_TARGET inline void fused_tile_bf16(const uint32_t* const* src, int64_t pairs, const uint16_t* w,
                                               float* const* dst) {
  constexpr int R = Bf16TileShape<kVectors>::kRows;
  constexpr int64_t cout = 16 * kVectors;
  __m512 acc[R][kVectors];
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < kVectors; ++v) acc[r][v] = _mm512_setzero_ps();
  for (int64_t q = 0; q < pairs; ++q) {
    __m512i wq[kVectors];
    for (int v = 0; v < kVectors; ++v) wq[v] = _mm512_loadu_si512(w + (q * cout + 16 * v) * 2);
    for (int r = 0; r < R; ++r) {
      const __m512i x = _mm512_set1_epi32(static_cast<int>(src[r][q]));
      for (int v = 0; v < kVectors; ++v) acc[r][v] = _mm512_dpbf16_ps(acc[r][v], (__m512bh)x, (__m512bh)wq[v]);
    }
  }
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < kVectors; ++v)
      _mm512_storeu_ps(dst[r] + 16 * v, _mm512_add_ps(_mm512_loadu_ps(dst[r] + 16 * v), acc[r][v]));
}

// The pairs [0, count) of one offset (rows sorted by destination), as fused_offset.
template <int kVectors>
STAL3D_BF16_TARGET inline void fused_offset_bf16(const uint32_t* src, int64_t pairs, const uint16_t* w, float* dst,
                                                 const int32_t* src_rows, const int32_t* dst_rows, int64_t count,
                                                 float* spare) {
  for_each_row_group<Bf16TileShape<kVectors>::kRows>(
      src, pairs, dst, 16 * kVectors, src_rows, dst_rows, count, spare,
      [&](const uint32_t* const* s, float* const* d) { fused_tile_bf16<kVectors>(s, pairs, w, d); });
}

// Dispatch on Cout; false when the shape has no BF16 tile (Cin odd, or Cout not 16/32/64/128).
STAL3D_BF16_TARGET inline bool fused_offset_bf16_any(const uint32_t* src, int64_t cin, const uint16_t* w, float* dst,
                                                     int64_t cout, const int32_t* src_rows, const int32_t* dst_rows,
                                                     int64_t count, float* spare) {
  if (cin % 2 != 0) return false;
  const int64_t pairs = cin / 2;
  switch (cout) {
    case 16: fused_offset_bf16<1>(src, pairs, w, dst, src_rows, dst_rows, count, spare); return true;
    case 32: fused_offset_bf16<2>(src, pairs, w, dst, src_rows, dst_rows, count, spare); return true;
    case 64: fused_offset_bf16<4>(src, pairs, w, dst, src_rows, dst_rows, count, spare); return true;
    case 128: fused_offset_bf16<8>(src, pairs, w, dst, src_rows, dst_rows, count, spare); return true;
    default: return false;
  }
}


// out[j] = a[j] | b[j] << 16 as BF16 bits, j < c: channel j of two rows as one dot-product word
// (b null: zeros).
STAL3D_BF16_TARGET inline void interleave_rows_bf16(const float* a, const float* b, int64_t c, uint32_t* out) {
  for (int64_t j = 0; j < c; j += 16) {
    const __mmask16 m = c - j >= 16 ? __mmask16(0xffff) : __mmask16((1u << (c - j)) - 1);
    const __m512i lo = _mm512_cvtepu16_epi32((__m256i)_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, a + j)));
    __m512i word = lo;
    if (b != nullptr) {
      const __m512i hi = _mm512_cvtepu16_epi32((__m256i)_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, b + j)));
      word = _mm512_or_si512(lo, _mm512_slli_epi32(hi, 16));
    }
    _mm512_mask_storeu_epi32(out + j, m, word);
  }
}

// [K, C_in, C_out] FP32 weights -> K packed blocks [C_in / 2][C_out] of words (W[2q][o], W[2q + 1][o]).
STAL3D_BF16_TARGET inline void pack_bf16_weights(const float* w, int64_t volume, int64_t cin, int64_t cout,
                                                 uint32_t* packed) {
  for (int64_t k = 0; k < volume; ++k)
    for (int64_t q = 0; q < cin / 2; ++q) {
      const float* rows = w + (k * cin + 2 * q) * cout;
      interleave_rows_bf16(rows, rows + cout, cout, packed + (k * cin / 2 + q) * cout);
    }
}

// dW_k += sum over the pairs of x[src_rows[p]]^T dy[dst_rows[p]] (FP32 x and dy, FP32 dW), the
// sum over pairs taken two at a time by the dot products: each chunk of pairs is first laid out as
// words of two pairs' values, x as [pairs / 2][Cin] and dy as [pairs / 2][Cout], in buffers that
// stay in L1 while blocks of kRows input channels x Cout accumulate in registers.
template <int kVectors>
struct Bf16WeightGradShape {
  static constexpr int kRows = kVectors == 1 ? 16 : kVectors == 2 ? 8 : kVectors == 4 ? 4 : 2;
  static constexpr int64_t kChunk = kBf16WeightGradChunk;
};

template <int kVectors, int R>
STAL3D_BF16_TARGET inline void fused_weight_grad_bf16(const float* x, int64_t cin, const float* dy,
                                                      const int32_t* src_rows, const int32_t* dst_rows,
                                                      int64_t count, float* dw, uint32_t* xw, uint32_t* gw) {
  using Shape = Bf16WeightGradShape<kVectors>;
  constexpr int64_t cout = 16 * kVectors;
  for (int64_t p0 = 0; p0 < count; p0 += Shape::kChunk) {
    const int64_t n = count - p0 < Shape::kChunk ? count - p0 : Shape::kChunk;
    const int64_t words = (n + 1) / 2;
    for (int64_t q = 0; q < words; ++q) {
      const int64_t a = p0 + 2 * q;
      const bool pair = 2 * q + 1 < n;
      interleave_rows_bf16(x + static_cast<int64_t>(src_rows[a]) * cin,
                           pair ? x + static_cast<int64_t>(src_rows[a + 1]) * cin : nullptr, cin, xw + q * cin);
      interleave_rows_bf16(dy + static_cast<int64_t>(dst_rows[a]) * cout,
                           pair ? dy + static_cast<int64_t>(dst_rows[a + 1]) * cout : nullptr, cout,
                           gw + q * cout);
    }
    for (int64_t i0 = 0; i0 < cin; i0 += R) {
      __m512 acc[R][kVectors];
      for (int i = 0; i < R; ++i)
        for (int v = 0; v < kVectors; ++v) acc[i][v] = _mm512_loadu_ps(dw + (i0 + i) * cout + 16 * v);
      for (int64_t q = 0; q < words; ++q) {
        __m512i g[kVectors];
        for (int v = 0; v < kVectors; ++v) g[v] = _mm512_loadu_si512(gw + q * cout + 16 * v);
        for (int i = 0; i < R; ++i) {
          const __m512i b = _mm512_set1_epi32(static_cast<int>(xw[q * cin + i0 + i]));
          for (int v = 0; v < kVectors; ++v) acc[i][v] = _mm512_dpbf16_ps(acc[i][v], (__m512bh)b, (__m512bh)g[v]);
        }
      }
      for (int i = 0; i < R; ++i)
        for (int v = 0; v < kVectors; ++v) _mm512_storeu_ps(dw + (i0 + i) * cout + 16 * v, acc[i][v]);
    }
  }
}

template <int kVectors>
STAL3D_BF16_TARGET inline bool fused_weight_grad_bf16_if_blocked(const float* x, int64_t cin, const float* dy,
                                                                 const int32_t* src_rows, const int32_t* dst_rows,
                                                                 int64_t count, float* dw, uint32_t* xw, uint32_t* gw) {
  // Channel blocks of kRows; of two where Cin is not a multiple (conv_input's 4 channels).
  constexpr int R = Bf16WeightGradShape<kVectors>::kRows;
  if (cin % R == 0) {
    fused_weight_grad_bf16<kVectors, R>(x, cin, dy, src_rows, dst_rows, count, dw, xw, gw);
  } else if (cin % 2 == 0) {
    fused_weight_grad_bf16<kVectors, 2>(x, cin, dy, src_rows, dst_rows, count, dw, xw, gw);
  } else {
    return false;
  }
  return true;
}

// Dispatch on Cout (Cin even); false when unsupported. xw and gw
// hold bf16_weight_grad_buffer_words(Cin) and (Cout) words.
STAL3D_BF16_TARGET inline bool fused_weight_grad_bf16_any(const float* x, int64_t cin, const float* dy, int64_t cout,
                                                          const int32_t* src_rows, const int32_t* dst_rows,
                                                          int64_t count, float* dw, uint32_t* xw, uint32_t* gw) {
  switch (cout) {
    case 16: return fused_weight_grad_bf16_if_blocked<1>(x, cin, dy, src_rows, dst_rows, count, dw, xw, gw);
    case 32: return fused_weight_grad_bf16_if_blocked<2>(x, cin, dy, src_rows, dst_rows, count, dw, xw, gw);
    case 64: return fused_weight_grad_bf16_if_blocked<4>(x, cin, dy, src_rows, dst_rows, count, dw, xw, gw);
    case 128: return fused_weight_grad_bf16_if_blocked<8>(x, cin, dy, src_rows, dst_rows, count, dw, xw, gw);
    default: return false;
  }
}

#pragma GCC diagnostic pop

#else
// Not x86-64: no BF16 tiles. The kernels refuse bf16 before they reach these (no AVX512-BF16).
inline void convert_to_bf16(const float*, uint16_t*, int64_t) {}
inline void pack_bf16_weights(const float*, int64_t, int64_t, int64_t, uint32_t*) {}
inline bool fused_offset_bf16_any(const uint32_t*, int64_t, const uint16_t*, float*, int64_t, const int32_t*,
                                  const int32_t*, int64_t, float*) {
  return false;
}
inline bool fused_weight_grad_bf16_any(const float*, int64_t, const float*, int64_t, const int32_t*, const int32_t*,
                                       int64_t, float*, uint32_t*, uint32_t*) {
  return false;
}
#endif  // STAL3D_HAS_BF16_TILES

// Words the two chunk buffers of fused_weight_grad_bf16_any need, each.
inline int64_t bf16_weight_grad_buffer_words(int64_t channels) { return kBf16WeightGradChunk / 2 * channels; }

inline bool bf16_tile_shape(int64_t cin, int64_t cout) {
  return STAL3D_HAS_BF16_TILES && cin % 2 == 0 && cin > 0 && (cout == 16 || cout == 32 || cout == 64 || cout == 128);
}

}  // namespace stal3d::ops::detail
