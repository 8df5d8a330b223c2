#pragma once
// The dense GEMM peak that the "fraction of" figures divide by: a 2048^3 product in FP32
// (oneDNN's sgemm, what the sparse tiles call) or in BF16 (at::mm on BF16 tensors, oneDNN's
// AVX512-BF16 kernel, FP32 accumulation). One cold run measured anywhere between 152 and 380 GF/s
// on this machine, which made the fractions swing 51-137 % between processes, so the peak is the
// median of nine runs after three warm-ups.

#include <ATen/ATen.h>
#include <dnnl.h>

#include "bench_util.h"

namespace stal3d::bench {

inline double gemm_peak_gflops(at::ScalarType dtype) {
  const int64_t n = 2048;
  const at::Tensor a = at::randn({n, n}).to(dtype), b = at::randn({n, n}).to(dtype);
  at::Tensor c = at::empty({n, n}, dtype);
  const double ms = dtype == at::kFloat ? median_ms(
                                              [&] {
                                                dnnl_sgemm('N', 'N', n, n, n, 1.0f, a.data_ptr<float>(), n,
                                                           b.data_ptr<float>(), n, 0.0f, c.data_ptr<float>(), n);
                                              },
                                              9, 3)
                                        : median_ms([&] { at::mm_out(c, a, b); }, 9, 3);
  return 2.0 * n * n * n / (ms * 1e6);
}

}  // namespace stal3d::bench
