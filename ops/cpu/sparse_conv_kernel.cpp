// CPU kernels of stal3d::sparse_conv and stal3d::sparse_conv_backward: gather -> GEMM -> scatter-add
// per kernel offset, in tiles of kTile rows.
//
// One parallel region per layer: each thread owns a contiguous range of destination rows (in
// chunks, the last of which a faster thread may take over) and walks every offset restricted to a
// chunk (pairs are sorted by destination row, so the sub-range is two binary searches). Within
// one offset a destination row receives at most one source row, so there are no atomics and no
// barriers between offsets. The submanifold centre offset is the identity and runs as one dense
// GEMM that also initialises the output.
//
// Backward: dX is the same kernel on the transposed rulebook with W_k^T (for submanifold layers the
// transposed rulebook is the rulebook itself with offsets mirrored, k <-> K-1-k); dW_k = X[in]^T dY[out]
// per offset, offsets handed out to threads as they come (each offset's gradient has a single writer).
//
// bf16: the same partition and tiles with BF16 products (sparse_fused_tile_bf16.h): the source
// table is converted to BF16 once per layer, the destinations and dW accumulate in FP32.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/util/Exception.h>
#include <torch/library.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <numeric>
#include <type_traits>
#include <utility>
#include <vector>

#include "ops/check.h"
#include "ops/cpu/chunk_range.h"
#include "ops/cpu/sparse_fused_tile.h"
#include "ops/cpu/sparse_fused_tile_bf16.h"
#include "ops/sparse/gemm.h"
#include "stal3d/ops/cpu_features.h"
#include "stal3d/ops/sparse_conv.h"

namespace stal3d::ops {
namespace {

constexpr int64_t kTile = 256;

template <typename T>
struct TileBuffers {
  std::vector<T> a, c;
};

template <typename T>
TileBuffers<T>& tile_buffers() {
  thread_local TileBuffers<T> b;
  return b;
}

// Row copy without a libc call per row: rows are 16-128 channels, and a memmove call per row cost
// more than the copy itself here. GCC turns a plain copy loop back into memmove, hence the
// attribute; the loop vectorizes to a few 64-byte moves.
template <typename T>
__attribute__((optimize("no-tree-loop-distribute-patterns"))) inline void copy_row(const T* __restrict s,
                                                                                   T* __restrict d, int64_t c) {
  for (int64_t j = 0; j < c; ++j) d[j] = s[j];
}

template <typename T>
inline void add_row(const T* __restrict s, T* __restrict d, int64_t c) {
  for (int64_t j = 0; j < c; ++j) d[j] += s[j];
}

// A rulebook view: pairs (src_rows[p], dst_rows[p]) of offset k are p in [splits[k], splits[k+1]),
// sorted by dst row; weights[k] is a [Cs, Cd] row-major block.
struct RuleView {
  const int32_t* src_rows;
  const int32_t* dst_rows;
  const int64_t* splits;
  int64_t volume;

  // The pairs [lo, hi) of offset k whose destination rows lie in [r0, r1) (two binary searches:
  // the pairs are sorted by destination).
  std::pair<int64_t, int64_t> pairs_into(int64_t k, int64_t r0, int64_t r1) const {
    const int32_t* first = dst_rows + splits[k];
    const int32_t* last = dst_rows + splits[k + 1];
    return {std::lower_bound(first, last, static_cast<int32_t>(r0)) - dst_rows,
            std::lower_bound(first, last, static_cast<int32_t>(r1)) - dst_rows};
  }
};

// dst[rows r0..r1) += sum_k src[src_rows] W_k over the pairs of those rows (identity_centre: the
// centre offset multiplies src rows r0..r1 directly and initialises dst; otherwise dst is zeroed).
template <typename T>
void gather_gemm_scatter(const T* src, int64_t cs, const T* weights, T* dst, int64_t cd, const RuleView& rb,
                         int64_t identity_centre, int64_t r0, int64_t r1) {
  if (r1 <= r0) return;
  if (identity_centre >= 0) {
    sparse::gemm(false, false, r1 - r0, cd, cs, T(1), src + r0 * cs, cs, weights + identity_centre * cs * cd, cd,
                 T(0), dst + r0 * cd, cd);
  } else {
    std::fill(dst + r0 * cd, dst + r1 * cd, T(0));
  }
  TileBuffers<T>& buf = tile_buffers<T>();
  if (static_cast<int64_t>(buf.a.size()) < kTile * cs) buf.a.resize(kTile * cs);
  if (static_cast<int64_t>(buf.c.size()) < kTile * cd) buf.c.resize(kTile * cd);
  T* a = buf.a.data();
  T* c = buf.c.data();
  for (int64_t k = 0; k < rb.volume; ++k) {
    if (k == identity_centre) continue;
    const auto [lo, hi] = rb.pairs_into(k, r0, r1);
    const T* w = weights + k * cs * cd;
    if constexpr (std::is_same_v<T, float>) {
      if (detail::fused_offset_any(src, cs, w, dst, cd, rb.src_rows + lo, rb.dst_rows + lo, hi - lo, c)) continue;
    }
    for (int64_t p0 = lo; p0 < hi; p0 += kTile) {
      const int64_t t = std::min(kTile, hi - p0);
      for (int64_t i = 0; i < t; ++i) {
        copy_row(src + static_cast<int64_t>(rb.src_rows[p0 + i]) * cs, a + i * cs, cs);
      }
      sparse::gemm(false, false, t, cd, cs, T(1), a, cs, w, cd, T(0), c, cd);
      for (int64_t i = 0; i < t; ++i) {
        add_row(c + i * cd, dst + static_cast<int64_t>(rb.dst_rows[p0 + i]) * cd, cd);
      }
    }
  }
}

// An optional per-channel y = y * scale + shift, then max(y, 0), applied by each thread to its own
// rows once they are complete (an eval-mode BatchNorm + ReLU folded into the layer).
template <typename T>
struct Epilogue {
  const T* scale = nullptr;  // null: none
  const T* shift = nullptr;
  bool relu = false;

  void apply(T* dst, int64_t cd, int64_t r0, int64_t r1) const {
    if (scale == nullptr) return;
    for (int64_t r = r0; r < r1; ++r) {
      T* row = dst + r * cd;
      for (int64_t j = 0; j < cd; ++j) {
        const T y = row[j] * scale[j] + shift[j];
        row[j] = relu && y < T(0) ? T(0) : y;
      }
    }
  }
};

// Runs body(r0, r1) over all destination rows, each thread its own contiguous share first
// (chunk_range.h); run_partitioned does it with gather_gemm_scatter.
template <typename Body>
void partition_rows(int64_t num_dst, Body&& body) {
  const int64_t threads = std::max<int64_t>(1, std::min<int64_t>(at::get_num_threads(), num_dst / 64 + 1));
  detail::parallel_with_stealing(num_dst, threads, /*chunks_per_thread=*/8, body);
}

template <typename T>
void run_partitioned(const T* src, int64_t cs, const T* weights, T* dst, int64_t cd, int64_t num_dst,
                     const RuleView& rb, int64_t identity_centre, const Epilogue<T>& epilogue = {}) {
  partition_rows(num_dst, [&](int64_t r0, int64_t r1) {
    gather_gemm_scatter(src, cs, weights, dst, cd, rb, identity_centre, r0, r1);
    epilogue.apply(dst, cd, r0, r1);
  });
}

// ---- BF16 compute (bf16 = true): FP32 tensors in and out, BF16 products, FP32 sums ----

// [N, C] FP32 -> [N, C] BF16, read by the tiles as C / 2 words per row.
at::Tensor bf16_table(const at::Tensor& src) {
  at::Tensor t = at::empty(src.sizes(), src.options().dtype(at::kBFloat16));
  const float* s = src.data_ptr<float>();
  auto* d = reinterpret_cast<uint16_t*>(t.data_ptr<at::BFloat16>());
  at::parallel_for(0, src.numel(), 1 << 14, [&](int64_t b, int64_t e) { detail::convert_to_bf16(s + b, d + b, e - b); });
  return t;
}

const uint32_t* table_words(const at::Tensor& table) {
  return reinterpret_cast<const uint32_t*>(table.data_ptr<at::BFloat16>());
}

// [K, Cs, Cd] FP32 -> the packed BF16 blocks of sparse_fused_tile_bf16.h.
at::Tensor bf16_packed_weights(const at::Tensor& w) {
  at::Tensor packed = at::empty(w.sizes(), w.options().dtype(at::kBFloat16));
  detail::pack_bf16_weights(w.data_ptr<float>(), w.size(0), w.size(1), w.size(2),
                            reinterpret_cast<uint32_t*>(packed.data_ptr<at::BFloat16>()));
  return packed;
}

// The rows r0..r1 as int32 (the identity offset of a submanifold layer run as a tile of pairs).
const int32_t* identity_rows(int64_t r0, int64_t r1) {
  thread_local std::vector<int32_t> rows;
  rows.resize(r1 - r0);
  std::iota(rows.begin(), rows.end(), static_cast<int32_t>(r0));
  return rows.data();
}

// gather_gemm_scatter with BF16 tiles; the caller has checked bf16_tile_shape(cs, cd).
void gather_gemm_scatter_bf16(const uint32_t* src, int64_t cs, const uint16_t* packed, float* dst, int64_t cd,
                              const RuleView& rb, int64_t identity_centre, int64_t r0, int64_t r1) {
  if (r1 <= r0) return;
  std::fill(dst + r0 * cd, dst + r1 * cd, 0.f);
  thread_local std::vector<float> spare;
  spare.resize(cd);
  for (int64_t k = 0; k < rb.volume; ++k) {
    const uint16_t* w = packed + k * cs * cd;
    if (k == identity_centre) {
      const int32_t* rows = identity_rows(r0, r1);
      detail::fused_offset_bf16_any(src, cs, w, dst, cd, rows, rows, r1 - r0, spare.data());
      continue;
    }
    const auto [lo, hi] = rb.pairs_into(k, r0, r1);
    detail::fused_offset_bf16_any(src, cs, w, dst, cd, rb.src_rows + lo, rb.dst_rows + lo, hi - lo, spare.data());
  }
}

// run_partitioned in BF16: src [N_src, cs] and weights [K, cs, cd] FP32, dst FP32.
void run_partitioned_bf16(const at::Tensor& src, int64_t cs, const at::Tensor& weights, float* dst, int64_t cd,
                          int64_t num_dst, const RuleView& rb, int64_t identity_centre,
                          const Epilogue<float>& epilogue = {}) {
  const at::Tensor table = bf16_table(src);
  const at::Tensor packed = bf16_packed_weights(weights);
  const uint32_t* words = table_words(table);
  const auto* w = reinterpret_cast<const uint16_t*>(packed.data_ptr<at::BFloat16>());
  partition_rows(num_dst, [&](int64_t r0, int64_t r1) {
    gather_gemm_scatter_bf16(words, cs, w, dst, cd, rb, identity_centre, r0, r1);
    epilogue.apply(dst, cd, r0, r1);
  });
}

// bf16 = true is refused on a CPU without AVX512-BF16 (never a silent FP32 run) and for
// non-float tensors. Shapes without a BF16 tile (odd Cs, Cd not 16/32/64/128) still run in FP32.
bool bf16_requested(bool bf16, const at::Tensor& features, const char* op) {
  if (!bf16) return false;
  TORCH_CHECK(cpu_has_avx512_bf16(), "stal3d::", op, ": bf16 = true needs a CPU with AVX512-BF16; this one has ",
              cpu_feature_summary());
  TORCH_CHECK(features.scalar_type() == at::kFloat, "stal3d::", op,
              ": bf16 = true computes float32 tensors in BF16, got ", features.scalar_type());
  return true;
}

struct ConvShapes {
  int64_t cout, volume, cin;
};

ConvShapes check_conv_inputs(const at::Tensor& features, const at::Tensor& weight, const at::Tensor& in_rows,
                             const at::Tensor& out_rows, const at::Tensor& splits, const char* op) {
  detail::check_shape(features, op, "features", 2, -1, -1, "[N, Cin]");
  detail::check_floating(features, op, "features");
  TORCH_CHECK(weight.dim() == 5, "stal3d::", op, ": weight must be [Cout, kD, kH, kW, Cin], got shape ",
              weight.sizes());
  detail::check_same_dtype(features, "features", weight, "weight", op);
  const ConvShapes s{weight.size(0), weight.size(1) * weight.size(2) * weight.size(3), weight.size(4)};
  TORCH_CHECK(features.size(1) == s.cin, "stal3d::", op, ": features have ", features.size(1),
              " channels but the weight expects Cin = ", s.cin);
  detail::check_shape(in_rows, op, "in_rows", 1);
  detail::check_shape(out_rows, op, "out_rows", 1);
  detail::check_shape(splits, op, "offset_splits", 1);
  TORCH_CHECK(in_rows.scalar_type() == at::kInt && out_rows.scalar_type() == at::kInt &&
                  splits.scalar_type() == at::kLong,
              "stal3d::", op, ": in_rows/out_rows must be int32 and offset_splits int64 (from sparse_conv_rulebook)");
  TORCH_CHECK(splits.size(0) == s.volume + 1, "stal3d::", op, ": offset_splits has ", splits.size(0),
              " entries but the kernel has ", s.volume, " offsets (expected ", s.volume + 1, ")");
  TORCH_CHECK(in_rows.size(0) == out_rows.size(0), "stal3d::", op, ": in_rows and out_rows differ in length");
  return s;
}

// One pass over the int32 rows (ATen's min and max would be two parallel reductions per layer).
void check_rows(const at::Tensor& rows, int64_t limit, const char* op, const char* name) {
  const int32_t* r = rows.data_ptr<int32_t>();
  const int64_t n = rows.numel();
  int32_t lo = 0, hi = -1;
  if (n > 0) lo = hi = r[0];
  for (int64_t i = 1; i < n; ++i) {
    lo = std::min(lo, r[i]);
    hi = std::max(hi, r[i]);
  }
  TORCH_CHECK(n == 0 || (lo >= 0 && hi < limit), "stal3d::", op, ": ", name, " must lie in [0, ", limit, "), got [",
              lo, ", ", hi, "]: the rulebook does not belong to these features");
}

// sparse_conv and sparse_conv_affine (scale/shift undefined: none).
at::Tensor sparse_conv_impl(const at::Tensor& features_in, const at::Tensor& weight, const at::Tensor& in_rows_in,
                            const at::Tensor& out_rows_in, const at::Tensor& splits_in, int64_t num_out, bool subm,
                            const at::Tensor& scale_in, const at::Tensor& shift_in, bool relu, bool bf16,
                            const char* op) {
  const ConvShapes s = check_conv_inputs(features_in, weight, in_rows_in, out_rows_in, splits_in, op);
  const at::Tensor features = features_in.contiguous(), in_rows = in_rows_in.contiguous(),
                   out_rows = out_rows_in.contiguous(), splits = splits_in.contiguous();
  TORCH_CHECK(num_out >= 0, "stal3d::", op, ": num_out must be >= 0");
  TORCH_CHECK(!subm || num_out == features.size(0), "stal3d::", op, ": a submanifold layer keeps its ",
              features.size(0), " sites, but num_out = ", num_out);
  const int64_t last_split = splits.data_ptr<int64_t>()[s.volume];
  TORCH_CHECK(last_split == in_rows.size(0), "stal3d::", op, ": offset_splits ends at ", last_split,
              " but there are ", in_rows.size(0), " pairs");
  check_rows(in_rows, features.size(0), op, "in_rows");
  check_rows(out_rows, num_out, op, "out_rows");
  at::Tensor scale, shift;
  if (scale_in.defined()) {
    for (const auto& [name, t] : {std::pair<const char*, const at::Tensor&>{"scale", scale_in}, {"shift", shift_in}}) {
      detail::check_shape(t, op, name, 1, s.cout, -1, "[Cout]");
      detail::check_same_dtype(t, name, features, "features", op);
    }
    scale = scale_in.contiguous();
    shift = shift_in.contiguous();
  }
  // [K, Cin, Cout] copy of the weight for the per-offset GEMMs.
  const at::Tensor w = weight.reshape({s.cout, s.volume, s.cin}).permute({1, 2, 0}).contiguous();
  at::Tensor out = at::empty({num_out, s.cout}, features.options());
  const RuleView rb{in_rows.data_ptr<int32_t>(), out_rows.data_ptr<int32_t>(), splits.data_ptr<int64_t>(),
                    s.volume};
  if (bf16_requested(bf16, features, op) && detail::bf16_tile_shape(s.cin, s.cout)) {
    Epilogue<float> epilogue;
    if (scale.defined()) epilogue = {scale.data_ptr<float>(), shift.data_ptr<float>(), relu};
    run_partitioned_bf16(features, s.cin, w, out.data_ptr<float>(), s.cout, num_out, rb, subm ? s.volume / 2 : -1,
                         epilogue);
    return out;
  }
  AT_DISPATCH_FLOATING_TYPES(features.scalar_type(), "sparse_conv", [&] {
    Epilogue<scalar_t> epilogue;
    if (scale.defined()) epilogue = {scale.data_ptr<scalar_t>(), shift.data_ptr<scalar_t>(), relu};
    run_partitioned<scalar_t>(features.data_ptr<scalar_t>(), s.cin, w.data_ptr<scalar_t>(),
                              out.data_ptr<scalar_t>(), s.cout, num_out, rb, subm ? s.volume / 2 : -1, epilogue);
  });
  return out;
}

at::Tensor sparse_conv_cpu(const at::Tensor& features, const at::Tensor& weight, const at::Tensor& in_rows,
                           const at::Tensor& out_rows, const at::Tensor& splits, int64_t num_out, bool subm,
                           bool bf16) {
  return sparse_conv_impl(features, weight, in_rows, out_rows, splits, num_out, subm, {}, {}, false, bf16,
                          "sparse_conv");
}

at::Tensor sparse_conv_affine_cpu(const at::Tensor& features, const at::Tensor& weight, const at::Tensor& in_rows,
                                  const at::Tensor& out_rows, const at::Tensor& splits, int64_t num_out, bool subm,
                                  const at::Tensor& scale, const at::Tensor& shift, bool relu, bool bf16) {
  TORCH_CHECK(scale.defined() && shift.defined(), "stal3d::sparse_conv_affine: scale and shift are required");
  return sparse_conv_impl(features, weight, in_rows, out_rows, splits, num_out, subm, scale, shift, relu, bf16,
                          "sparse_conv_affine");
}

// Per offset, the pairs re-sorted by input row (the destination of dX), for strided layers.
struct Transposed {
  at::Tensor src_rows, dst_rows;  // src = output row (of dY), dst = input row (of dX)
};

Transposed transpose_rulebook(const at::Tensor& in_rows, const at::Tensor& out_rows, const at::Tensor& splits,
                              int64_t volume) {
  const int64_t p = in_rows.size(0);
  Transposed t{at::empty({p}, at::kInt), at::empty({p}, at::kInt)};
  const int32_t* in = in_rows.data_ptr<int32_t>();
  const int32_t* out = out_rows.data_ptr<int32_t>();
  const int64_t* s = splits.data_ptr<int64_t>();
  int32_t* ts = t.src_rows.data_ptr<int32_t>();
  int32_t* td = t.dst_rows.data_ptr<int32_t>();
  at::parallel_for(0, volume, 1, [&](int64_t b, int64_t e) {
    thread_local std::vector<uint64_t> packed;
    for (int64_t k = b; k < e; ++k) {
      packed.clear();
      for (int64_t q = s[k]; q < s[k + 1]; ++q)
        packed.push_back((static_cast<uint64_t>(in[q]) << 32) | static_cast<uint32_t>(out[q]));
      std::sort(packed.begin(), packed.end());
      for (size_t q = 0; q < packed.size(); ++q) {
        td[s[k] + q] = static_cast<int32_t>(packed[q] >> 32);
        ts[s[k] + q] = static_cast<int32_t>(packed[q] & 0xffffffffu);
      }
    }
  });
  return t;
}

// dW_k with BF16 products; false (w left zero) when the shape has no BF16 kernel.
bool weight_grad_offset_bf16(const float* x, int64_t cin, const float* dy, int64_t cout, const RuleView& rb, int64_t k,
                             int64_t identity_centre, int64_t num_rows, float* w) {
  thread_local std::vector<uint32_t> xw, gw;
  xw.resize(detail::bf16_weight_grad_buffer_words(cin));
  gw.resize(detail::bf16_weight_grad_buffer_words(cout));
  std::fill(w, w + cin * cout, 0.f);
  if (k == identity_centre) {
    const int32_t* rows = identity_rows(0, num_rows);
    return detail::fused_weight_grad_bf16_any(x, cin, dy, cout, rows, rows, num_rows, w, xw.data(), gw.data());
  }
  const int64_t lo = rb.splits[k];
  return detail::fused_weight_grad_bf16_any(x, cin, dy, cout, rb.src_rows + lo, rb.dst_rows + lo,
                                            rb.splits[k + 1] - lo, w, xw.data(), gw.data());
}

// dW_k = X[in]^T dY[out] over the pairs of offset k.
template <typename T>
void weight_grad_offset(const T* x, int64_t cin, const T* dy, int64_t cout, const RuleView& rb, int64_t k,
                        int64_t identity_centre, int64_t num_rows, bool bf16, T* dw) {
  TileBuffers<T>& buf = tile_buffers<T>();
  if (static_cast<int64_t>(buf.a.size()) < kTile * cin) buf.a.resize(kTile * cin);
  if (static_cast<int64_t>(buf.c.size()) < kTile * cout) buf.c.resize(kTile * cout);
  T* a = buf.a.data();
  T* g = buf.c.data();
  T* w = dw + k * cin * cout;
  if constexpr (std::is_same_v<T, float>) {
    if (bf16 && weight_grad_offset_bf16(x, cin, dy, cout, rb, k, identity_centre, num_rows, w)) return;
  }
  if (k == identity_centre) {
    sparse::gemm(true, false, cin, cout, num_rows, T(1), x, cin, dy, cout, T(0), w, cout);
    return;
  }
  std::fill(w, w + cin * cout, T(0));
  if constexpr (std::is_same_v<T, float>) {
    const int64_t lo = rb.splits[k];
    if (detail::fused_weight_grad_any(x, cin, dy, cout, rb.src_rows + lo, rb.dst_rows + lo, rb.splits[k + 1] - lo, w))
      return;
  }
  for (int64_t p0 = rb.splits[k]; p0 < rb.splits[k + 1]; p0 += kTile) {
    const int64_t t = std::min(kTile, rb.splits[k + 1] - p0);
    for (int64_t i = 0; i < t; ++i) {
      copy_row(x + static_cast<int64_t>(rb.src_rows[p0 + i]) * cin, a + i * cin, cin);
      copy_row(dy + static_cast<int64_t>(rb.dst_rows[p0 + i]) * cout, g + i * cout, cout);
    }
    sparse::gemm(true, false, cin, cout, t, T(1), a, cin, g, cout, T(1), w, cout);
  }
}

std::tuple<at::Tensor, at::Tensor> sparse_conv_backward_cpu(const at::Tensor& grad_in, const at::Tensor& features_in,
                                                            const at::Tensor& weight, const at::Tensor& in_rows_in,
                                                            const at::Tensor& out_rows_in,
                                                            const at::Tensor& splits_in, bool subm,
                                                            std::array<bool, 2> mask, bool bf16) {
  const ConvShapes s =
      check_conv_inputs(features_in, weight, in_rows_in, out_rows_in, splits_in, "sparse_conv_backward");
  detail::check_shape(grad_in, "sparse_conv_backward", "grad_out", 2, s.cout, -1, "[N_out, Cout]");
  detail::check_same_dtype(grad_in, "grad_out", features_in, "features", "sparse_conv_backward");
  const at::Tensor dy = grad_in.contiguous(), x = features_in.contiguous(), in_rows = in_rows_in.contiguous(),
                   out_rows = out_rows_in.contiguous(), splits = splits_in.contiguous();
  const int64_t n_in = x.size(0), n_out = dy.size(0);
  check_rows(in_rows, n_in, "sparse_conv_backward", "in_rows");
  check_rows(out_rows, n_out, "sparse_conv_backward", "out_rows");
  const int64_t centre = subm ? s.volume / 2 : -1;
  bf16 = bf16_requested(bf16, x, "sparse_conv_backward");
  // dX is the forward kernel from Cout to Cin channels.
  const bool bf16_dx = bf16 && detail::bf16_tile_shape(s.cout, s.cin);
  at::Tensor grad_x, grad_w;
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "sparse_conv_backward", [&] {
    using T = scalar_t;
    if (mask[0]) {
      grad_x = at::empty({n_in, s.cin}, x.options());
      // [K, Cout, Cin]: W_k^T per offset.
      at::Tensor wt = weight.reshape({s.cout, s.volume, s.cin}).permute({1, 0, 2});
      if (subm) {
        // Forward offset k holds pairs (in = j, out = i); the mirrored offset K-1-k holds (in = i, out = j)
        // sorted by j. Read as (source dY row i, destination dX row j) it is offset k seen from the input
        // side, already sorted by destination, so the rulebook serves as its own transpose with the
        // weights flipped along the offset axis.
        wt = wt.flip({0});
        const RuleView mirrored{in_rows.data_ptr<int32_t>(), out_rows.data_ptr<int32_t>(),
                                splits.data_ptr<int64_t>(), s.volume};
        const at::Tensor wtc = wt.contiguous();
        if (bf16_dx) {
          run_partitioned_bf16(dy, s.cout, wtc, grad_x.data_ptr<float>(), s.cin, n_in, mirrored, centre);
        } else {
          run_partitioned<T>(dy.data_ptr<T>(), s.cout, wtc.data_ptr<T>(), grad_x.data_ptr<T>(), s.cin, n_in,
                             mirrored, centre);
        }
      } else {
        const Transposed tr = transpose_rulebook(in_rows, out_rows, splits, s.volume);
        const RuleView rb{tr.src_rows.data_ptr<int32_t>(), tr.dst_rows.data_ptr<int32_t>(),
                          splits.data_ptr<int64_t>(), s.volume};
        const at::Tensor wtc = wt.contiguous();
        if (bf16_dx) {
          run_partitioned_bf16(dy, s.cout, wtc, grad_x.data_ptr<float>(), s.cin, n_in, rb, -1);
        } else {
          run_partitioned<T>(dy.data_ptr<T>(), s.cout, wtc.data_ptr<T>(), grad_x.data_ptr<T>(), s.cin, n_in, rb, -1);
        }
      }
    }
    if (mask[1]) {
      at::Tensor dw = at::empty({s.volume, s.cin, s.cout}, x.options());
      const int64_t* sp = splits.data_ptr<int64_t>();
      // Longest processing time first: the offsets by decreasing work (face offsets carry most pairs),
      std::vector<int64_t> order(s.volume);
      std::iota(order.begin(), order.end(), 0);
      auto work = [&](int64_t k) { return k == centre ? n_in : sp[k + 1] - sp[k]; };
      std::sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return work(a) > work(b); });
      // handed out in that order as the threads come, so that a slower core takes fewer.
      const int64_t threads = std::max<int64_t>(1, std::min<int64_t>(at::get_num_threads(), s.volume));
      const RuleView rb{in_rows.data_ptr<int32_t>(), out_rows.data_ptr<int32_t>(), sp, s.volume};
      std::atomic<int64_t> next{0};
      at::parallel_for(0, threads, 1, [&](int64_t, int64_t) {
        for (int64_t i = next++; i < s.volume; i = next++)
          weight_grad_offset<T>(x.data_ptr<T>(), s.cin, dy.data_ptr<T>(), s.cout, rb, order[i], centre, n_in, bf16,
                                dw.data_ptr<T>());
      });
      grad_w = dw.permute({2, 0, 1}).reshape(weight.sizes()).contiguous();
    }
  });
  return {grad_x, grad_w};
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) {
  m.impl("sparse_conv", &sparse_conv_cpu);
  m.impl("sparse_conv_affine", &sparse_conv_affine_cpu);
  m.impl("sparse_conv_backward", &sparse_conv_backward_cpu);
}

}  // namespace stal3d::ops
