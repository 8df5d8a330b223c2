// CPU kernel of stal3d::sparse_conv_rulebook.
//
// Both builders work on linear keys ((b * D + z) * H + y) * W + x of sorted indices instead of a hash
// table: sort-and-merge was measured 3x faster than hashing on this class of machine, because a
// hash table over a LiDAR level does not fit L2 and every probe misses.
//  - Submanifold: for each kernel row (kd, kh) before the centre, a two-pointer merge of the sorted
//    keys against the keys shifted by that row's offset finds the neighbour pairs of all its kw
//    taps; each match also gives the mirrored pair of the opposite offset. Matches are confirmed on the coordinates, so a
//    shift that wraps across the x or y border (same linear key, different row) never aliases.
//  - Strided: every input emits the (output key, input row, offset) tuples it reaches (1-8 per
//    input for k3 s2, from per-axis tap tables); a radix sort by output key gives the output sites
//    in (b, z, y, x) order and a counting pass buckets the pairs per offset, already sorted by
//    output row, straight into the output tensors.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/util/Exception.h>
#include <torch/library.h>

#include <array>
#include <atomic>
#include <vector>

#include "ops/check.h"
#include "ops/sparse/radix_sort.h"
#include "stal3d/ops/sparse_conv.h"

namespace stal3d::ops {
namespace {

using Shape3 = std::array<int64_t, 3>;

Shape3 to3(c10::IntArrayRef v) { return {v[0], v[1], v[2]}; }

// Validates indices [N, 4] int32 (b, z, y, x): in range and strictly increasing in key order.
void check_indices(const at::Tensor& indices, const Shape3& shape, int64_t batch_size) {
  detail::check_shape(indices, "sparse_conv_rulebook", "indices", 2, 4, -1, "[N, 4] = (b, z, y, x)");
  TORCH_CHECK(indices.scalar_type() == at::kInt, "stal3d::sparse_conv_rulebook: indices must be int32, got ",
              indices.scalar_type());
  TORCH_CHECK(batch_size > 0, "stal3d::sparse_conv_rulebook: batch_size must be positive, got ", batch_size);
  const int64_t n = indices.size(0);
  const int32_t* idx = indices.data_ptr<int32_t>();
  int64_t prev = -1;
  for (int64_t i = 0; i < n; ++i) {
    const int32_t* r = idx + 4 * i;
    TORCH_CHECK(r[0] >= 0 && r[0] < batch_size && r[1] >= 0 && r[1] < shape[0] && r[2] >= 0 &&
                    r[2] < shape[1] && r[3] >= 0 && r[3] < shape[2],
                "stal3d::sparse_conv_rulebook: indices row ", i, " = (", r[0], ", ", r[1], ", ", r[2], ", ",
                r[3], ") is outside batch ", batch_size, " x spatial shape (", shape[0], ", ", shape[1],
                ", ", shape[2], ")");
    const int64_t key = ((int64_t(r[0]) * shape[0] + r[1]) * shape[1] + r[2]) * shape[2] + r[3];
    TORCH_CHECK(key > prev, "stal3d::sparse_conv_rulebook: indices must be sorted by (b, z, y, x) without "
                "duplicates; row ", i, " ", key == prev ? "duplicates" : "comes before", " row ", i - 1,
                " (sort once with SparseTensor::from_unsorted)");
    prev = key;
  }
}

// A line each: threads append to different offsets' vectors at once, and their end pointers must
// not share a cache line (that doubled the submanifold build when threads took interleaved rows).
struct alignas(64) Pairs {
  std::vector<int32_t> in, out;
};

std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> pack(const at::Tensor& out_indices,
                                                              const std::vector<Pairs>& per_offset) {
  const int64_t k = static_cast<int64_t>(per_offset.size());
  at::Tensor splits = at::empty({k + 1}, at::kLong);
  int64_t* s = splits.data_ptr<int64_t>();
  s[0] = 0;
  for (int64_t i = 0; i < k; ++i) s[i + 1] = s[i] + static_cast<int64_t>(per_offset[i].in.size());
  at::Tensor in_rows = at::empty({s[k]}, at::kInt), out_rows = at::empty({s[k]}, at::kInt);
  int32_t* ip = in_rows.data_ptr<int32_t>();
  int32_t* op = out_rows.data_ptr<int32_t>();
  at::parallel_for(0, k, 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      std::copy(per_offset[i].in.begin(), per_offset[i].in.end(), ip + s[i]);
      std::copy(per_offset[i].out.begin(), per_offset[i].out.end(), op + s[i]);
    }
  });
  return {out_indices, in_rows, out_rows, splits};
}

// Scratch reused across calls (per calling thread): the rulebook of each frame is rebuilt, and
// fresh vectors would page-fault on every build.
struct RulebookScratch {
  std::vector<int64_t> keys;
  std::vector<Pairs> pairs;
  std::vector<uint64_t> tuples, sort_buffer;
  std::vector<int64_t> tuple_count;
  std::vector<int64_t> out_keys;
};

RulebookScratch& scratch() {
  thread_local RulebookScratch s;
  return s;
}

std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> build_subm(const at::Tensor& indices,
                                                                    const Shape3& shape,
                                                                    const Shape3& kernel,
                                                                    const Shape3& dilation) {
  for (int a = 0; a < 3; ++a) {
    TORCH_CHECK(kernel[a] % 2 == 1, "stal3d::sparse_conv_rulebook: submanifold kernels must be odd, got ",
                kernel[a], " on axis ", a);
  }
  const int64_t n = indices.size(0);
  const int32_t* idx = indices.data_ptr<int32_t>();
  RulebookScratch& ws = scratch();
  ws.keys.resize(n);
  for (int64_t i = 0; i < n; ++i) {
    const int32_t* r = idx + 4 * i;
    ws.keys[i] = ((int64_t(r[0]) * shape[0] + r[1]) * shape[1] + r[2]) * shape[2] + r[3];
  }
  const int64_t volume = kernel[0] * kernel[1] * kernel[2];
  ws.pairs.resize(volume);
  for (auto& p : ws.pairs) {
    p.in.clear();
    p.out.clear();
  }
  const int64_t* key = ws.keys.data();
  const int64_t kd_n = kernel[0], kh_n = kernel[1], kw_n = kernel[2];
  const int64_t cz = kd_n / 2, cy = kh_n / 2, cx = kw_n / 2;
  const int64_t reach_x = cx * dilation[2];
  // Without dilation every candidate in the window is a tap: no integer division per candidate.
  const bool unit_dilation = dilation[2] == 1;
  // One merge per (kd, kh) row of the kernel handles all its kw taps at once: the candidates of a
  // site lie in one key window [key + delta - reach_x, key + delta + reach_x]. Rows before the
  // centre row emit their pairs and the mirrored ones; the centre row itself only looks left.
  const int64_t centre_row = cz * kh_n + cy;
  auto emit = [&](int64_t k, int64_t in, int64_t out) {
    ws.pairs[k].in.push_back(static_cast<int32_t>(in));
    ws.pairs[k].out.push_back(static_cast<int32_t>(out));
    ws.pairs[volume - 1 - k].in.push_back(static_cast<int32_t>(out));
    ws.pairs[volume - 1 - k].out.push_back(static_cast<int32_t>(in));
  };
  // Kernel rows are handed out as the threads come, the centre row (half the work of the others)
  // last: an even static split gave one of two threads 3 of the 5 rows of a 3x3x3 kernel.
  std::atomic<int64_t> next_row{0};
  at::parallel_for(0, std::min<int64_t>(centre_row + 1, at::get_num_threads()), 1, [&](int64_t, int64_t) {
    for (int64_t row = next_row++; row <= centre_row; row = next_row++) {
      const int64_t kd = row / kh_n, kh = row % kh_n;
      const int64_t dz = (kd - cz) * dilation[0], dy = (kh - cy) * dilation[1];
      const int64_t delta = (dz * shape[1] + dy) * shape[2];
      if (row < centre_row) {
        int64_t j = 0;
        for (int64_t i = 0; i < n; ++i) {
          const int64_t base = key[i] + delta;
          while (j < n && key[j] < base - reach_x) ++j;
          const int32_t* ri = idx + 4 * i;
          for (int64_t m = j; m < n && key[m] <= base + reach_x; ++m) {
            const int64_t dx = key[m] - base;
            if (!unit_dilation && dx % dilation[2] != 0) continue;
            const int32_t* rm = idx + 4 * m;
            // Same linear key offset but another row of the grid: a shift across the border.
            if (rm[0] != ri[0] || rm[1] != ri[1] + dz || rm[2] != ri[2] + dy || rm[3] != ri[3] + dx) continue;
            emit((kd * kh_n + kh) * kw_n + (unit_dilation ? dx : dx / dilation[2]) + cx, m, i);
          }
        }
      } else {
        for (int64_t i = 0; i < n; ++i) {
          const int32_t* ri = idx + 4 * i;
          for (int64_t m = i - 1; m >= 0 && key[i] - key[m] <= reach_x; --m) {
            const int64_t dx = key[m] - key[i];
            if (!unit_dilation && dx % dilation[2] != 0) continue;
            const int32_t* rm = idx + 4 * m;
            if (rm[0] != ri[0] || rm[1] != ri[1] || rm[2] != ri[2] || rm[3] != ri[3] + dx) continue;
            emit((kd * kh_n + kh) * kw_n + (unit_dilation ? dx : dx / dilation[2]) + cx, m, i);
          }
        }
      }
    }
  });
  return pack(indices, ws.pairs);
}

std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> build_strided(const at::Tensor& indices,
                                                                       const Shape3& shape,
                                                                       int64_t batch_size,
                                                                       const Shape3& kernel,
                                                                       const Shape3& stride,
                                                                       const Shape3& padding,
                                                                       const Shape3& dilation) {
  const std::vector<int64_t> out_shape_v = sparse_conv_output_shape(shape, kernel, stride, padding, dilation);
  const Shape3 out_shape{out_shape_v[0], out_shape_v[1], out_shape_v[2]};
  const int64_t n = indices.size(0);
  const int32_t* idx = indices.data_ptr<int32_t>();
  const int64_t volume = kernel[0] * kernel[1] * kernel[2];
  const uint64_t max_out_key = static_cast<uint64_t>(batch_size * out_shape[0] * out_shape[1] * out_shape[2]);
  const int key_bits = sparse::bits_for(max_out_key);
  const int offset_bits = sparse::bits_for(static_cast<uint64_t>(volume));
  const int row_bits = sparse::bits_for(static_cast<uint64_t>(n));
  TORCH_CHECK(key_bits + offset_bits + row_bits <= 64, "stal3d::sparse_conv_rulebook: output grid of ",
              max_out_key, " sites with ", n, " inputs is too large to pack into 64-bit sort keys");

  // Taps per axis that land on an output site: (p + pad - t * dil) divisible by the stride and in
  // range. Tabulated per input coordinate once per call: computed per input they were two integer
  // divisions per tap, most of the build's time.
  struct AxisTaps {
    std::vector<int32_t> first, tap, pos;  // the taps of coordinate p are [first[p], first[p + 1])
  };
  std::array<AxisTaps, 3> axis_taps;
  for (int axis = 0; axis < 3; ++axis) {
    AxisTaps& table = axis_taps[axis];
    table.first.assign(shape[axis] + 1, 0);
    for (int64_t p = 0; p < shape[axis]; ++p) {
      for (int64_t t = 0; t < kernel[axis]; ++t) {
        const int64_t num = p + padding[axis] - t * dilation[axis];
        if (num < 0 || num % stride[axis] != 0 || num / stride[axis] >= out_shape[axis]) continue;
        table.tap.push_back(static_cast<int32_t>(t));
        table.pos.push_back(static_cast<int32_t>(num / stride[axis]));
      }
      table.first[p + 1] = static_cast<int32_t>(table.tap.size());
    }
  }
  // The tuple (output key, offset, input row) packed with the key in the low bits: a stable sort on
  // those bits orders by output site, and the offset and row ride along.
  const int k_shift = key_bits, row_shift = key_bits + offset_bits;
  auto emit = [&](int64_t i, uint64_t* out) {
    const int32_t* r = idx + 4 * i;
    const AxisTaps &az = axis_taps[0], &ay = axis_taps[1], &ax = axis_taps[2];
    for (int32_t a = az.first[r[1]]; a < az.first[r[1] + 1]; ++a)
      for (int32_t b = ay.first[r[2]]; b < ay.first[r[2] + 1]; ++b)
        for (int32_t c = ax.first[r[3]]; c < ax.first[r[3] + 1]; ++c) {
          const uint64_t okey = static_cast<uint64_t>(
              ((r[0] * out_shape[0] + az.pos[a]) * out_shape[1] + ay.pos[b]) * out_shape[2] + ax.pos[c]);
          const uint64_t k = static_cast<uint64_t>((az.tap[a] * kernel[1] + ay.tap[b]) * kernel[2] + ax.tap[c]);
          *out++ = okey | (k << k_shift) | (static_cast<uint64_t>(i) << row_shift);
        }
  };
  auto taps_of = [&](int axis, int32_t p) {
    return static_cast<int64_t>(axis_taps[axis].first[p + 1] - axis_taps[axis].first[p]);
  };

  RulebookScratch& ws = scratch();
  // Count (a product of the per-axis tap counts), prefix-sum, then fill in parallel so the tuple
  // array is written once.
  ws.tuple_count.assign(n + 1, 0);
  at::parallel_for(0, n, 4096, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int32_t* r = idx + 4 * i;
      ws.tuple_count[i + 1] = taps_of(0, r[1]) * taps_of(1, r[2]) * taps_of(2, r[3]);
    }
  });
  for (int64_t i = 0; i < n; ++i) ws.tuple_count[i + 1] += ws.tuple_count[i];
  ws.tuples.resize(ws.tuple_count[n]);
  at::parallel_for(0, n, 2048, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) emit(i, ws.tuples.data() + ws.tuple_count[i]);
  });
  sparse::radix_sort_u64(ws.tuples, ws.sort_buffer, key_bits);

  // Output sites are the distinct keys; the pairs are bucketed per offset straight into the output
  // tensors, in output order (a counting pass, then a filling one).
  const uint64_t key_mask = (uint64_t(1) << key_bits) - 1;
  const uint64_t k_mask = (uint64_t(1) << offset_bits) - 1;
  const int64_t total = static_cast<int64_t>(ws.tuples.size());
  at::Tensor splits = at::zeros({volume + 1}, at::kLong);
  int64_t* sp = splits.data_ptr<int64_t>();
  int64_t num_out = 0;
  {
    uint64_t last = ~uint64_t(0);
    for (const uint64_t t : ws.tuples) {
      ++sp[((t >> k_shift) & k_mask) + 1];
      num_out += (t & key_mask) != last;
      last = t & key_mask;
    }
  }
  for (int64_t k = 0; k < volume; ++k) sp[k + 1] += sp[k];
  at::Tensor in_rows = at::empty({total}, at::kInt), out_rows = at::empty({total}, at::kInt);
  at::Tensor out_indices = at::empty({num_out, 4}, at::kInt);
  int32_t* ip = in_rows.data_ptr<int32_t>();
  int32_t* op = out_rows.data_ptr<int32_t>();
  std::vector<int64_t>& out_keys = ws.out_keys;
  out_keys.resize(num_out);
  {
    std::vector<int64_t> next(sp, sp + volume);
    uint64_t last = ~uint64_t(0);
    int64_t row = -1;
    for (const uint64_t t : ws.tuples) {
      const uint64_t okey = t & key_mask;
      if (okey != last) {
        out_keys[++row] = static_cast<int64_t>(okey);
        last = okey;
      }
      const int64_t slot = next[(t >> k_shift) & k_mask]++;
      ip[slot] = static_cast<int32_t>(t >> row_shift);
      op[slot] = static_cast<int32_t>(row);
    }
  }
  int32_t* oi = out_indices.data_ptr<int32_t>();
  at::parallel_for(0, num_out, 4096, [&](int64_t b, int64_t e) {
    for (int64_t o = b; o < e; ++o) {
      int64_t key = out_keys[o];
      oi[4 * o + 3] = static_cast<int32_t>(key % out_shape[2]);
      key /= out_shape[2];
      oi[4 * o + 2] = static_cast<int32_t>(key % out_shape[1]);
      key /= out_shape[1];
      oi[4 * o + 1] = static_cast<int32_t>(key % out_shape[0]);
      oi[4 * o + 0] = static_cast<int32_t>(key / out_shape[0]);
    }
  });
  return {out_indices, in_rows, out_rows, splits};
}

std::tuple<at::Tensor, at::Tensor, at::Tensor, at::Tensor> sparse_conv_rulebook_cpu(
    const at::Tensor& indices_in, c10::IntArrayRef spatial_shape, int64_t batch_size,
    c10::IntArrayRef kernel_size, c10::IntArrayRef stride, c10::IntArrayRef padding,
    c10::IntArrayRef dilation, bool subm) {
  // Validates the geometry arguments as a side effect.
  sparse_conv_output_shape(spatial_shape, kernel_size, stride, padding, dilation);
  const at::Tensor indices = indices_in.contiguous();
  const Shape3 shape = to3(spatial_shape);
  check_indices(indices, shape, batch_size);
  if (subm) {
    for (int a = 0; a < 3; ++a) {
      TORCH_CHECK(stride[a] == 1, "stal3d::sparse_conv_rulebook: submanifold convolution needs stride 1, got ",
                  stride[a], " on axis ", a);
    }
    return build_subm(indices, shape, to3(kernel_size), to3(dilation));
  }
  return build_strided(indices, shape, batch_size, to3(kernel_size), to3(stride), to3(padding), to3(dilation));
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) { m.impl("sparse_conv_rulebook", &sparse_conv_rulebook_cpu); }

}  // namespace stal3d::ops
