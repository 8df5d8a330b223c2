// CPU kernels of stal3d::batch_norm_relu and its backward. Forward: column sums (one pass), then
// the normalisation with the ReLU (one pass); backward: the two column sums it needs (one pass),
// then the input gradient (one pass). Column sums are taken per chunk of rows in the features'
// dtype over short runs and added up in double; the chunks depend on N only, so the results do not
// depend on the thread count.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/util/Exception.h>
#include <torch/library.h>

#include <algorithm>
#include <cmath>
#include <type_traits>
#include <vector>

#include "ops/check.h"
#include "stal3d/ops/batch_norm_relu.h"

namespace stal3d::ops {
namespace {

// Rows per run summed in the features' dtype before going into the double totals.
constexpr int64_t kRun = 32;

int64_t chunks_for(int64_t n) { return std::clamp<int64_t>(n / 2048, 1, 64); }

// Calls f(std::integral_constant<int64_t, W>{}) with W = c for the backbone's widths, so that the
// loops over a row have a fixed trip count and the run sums stay in registers, and W = 0 (the
// width known at run time only) otherwise.
template <typename F>
void with_width(int64_t c, const F& f) {
  switch (c) {
    case 16: f(std::integral_constant<int64_t, 16>{}); break;
    case 32: f(std::integral_constant<int64_t, 32>{}); break;
    case 64: f(std::integral_constant<int64_t, 64>{}); break;
    case 128: f(std::integral_constant<int64_t, 128>{}); break;
    default: f(std::integral_constant<int64_t, 0>{}); break;
  }
}

// Two column sums over all rows: row_terms(r, a, b) adds row r's terms of both into a and b.
template <typename T, int64_t W, typename Row>
void column_sums(int64_t n, int64_t c, const Row& row_terms, std::vector<double>& first,
                 std::vector<double>& second) {
  const int64_t chunks = chunks_for(n);
  std::vector<double> s1(chunks * c, 0.0), s2(chunks * c, 0.0);
  const auto sum_chunk = [&](int64_t k, T* __restrict a, T* __restrict b) {
    double* __restrict t1 = s1.data() + k * c;
    double* __restrict t2 = s2.data() + k * c;
    const int64_t r_end = n * (k + 1) / chunks;
    for (int64_t r0 = n * k / chunks; r0 < r_end; r0 += kRun) {
      for (int64_t j = 0; j < (W ? W : c); ++j) a[j] = b[j] = T(0);
      for (int64_t r = r0; r < std::min(r_end, r0 + kRun); ++r) row_terms(r, a, b);
      for (int64_t j = 0; j < (W ? W : c); ++j) {
        t1[j] += a[j];
        t2[j] += b[j];
      }
    }
  };
  at::parallel_for(0, chunks, 1, [&](int64_t begin, int64_t end) {
    if constexpr (W > 0) {
      alignas(64) T a[W], b[W];
      for (int64_t k = begin; k < end; ++k) sum_chunk(k, a, b);
    } else {
      std::vector<T> a(c), b(c);
      for (int64_t k = begin; k < end; ++k) sum_chunk(k, a.data(), b.data());
    }
  });
  first.assign(c, 0.0);
  second.assign(c, 0.0);
  for (int64_t k = 0; k < chunks; ++k) {
    for (int64_t j = 0; j < c; ++j) {
      first[j] += s1[k * c + j];
      second[j] += s2[k * c + j];
    }
  }
}

void check_params(const at::Tensor& features, const at::Tensor& t, const char* op, const char* name) {
  detail::check_shape(t, op, name, 1, features.size(1));
  detail::check_same_dtype(features, "features", t, name, op);
}

std::tuple<at::Tensor, at::Tensor, at::Tensor> batch_norm_relu_cpu(const at::Tensor& features_in,
                                                                   const at::Tensor& weight_in,
                                                                   const at::Tensor& bias_in, double eps, bool relu) {
  const char* op = "batch_norm_relu";
  detail::check_shape(features_in, op, "features", 2, -1, -1, "[N, C]");
  detail::check_floating(features_in, op, "features");
  check_params(features_in, weight_in, op, "weight");
  check_params(features_in, bias_in, op, "bias");
  const int64_t n = features_in.size(0), c = features_in.size(1);
  TORCH_CHECK(n >= 2, "stal3d::batch_norm_relu: batch statistics need at least 2 rows, got ", n);
  TORCH_CHECK(std::isfinite(eps) && eps > 0, "stal3d::batch_norm_relu: eps must be positive, got ", eps);
  const at::Tensor x = features_in.contiguous(), weight = weight_in.contiguous(), bias = bias_in.contiguous();
  at::Tensor y = at::empty_like(x), mean = at::empty({c}, x.options()), var = at::empty({c}, x.options());
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "batch_norm_relu", [&] {
   with_width(c, [&](auto width) {
    constexpr int64_t W = decltype(width)::value;
    using T = scalar_t;
    const T* xp = x.data_ptr<T>();
    // Sums of x - x[0]: the variance as E[d^2] - E[d]^2 then cancels only as much as the
    // features spread, not as much as their mean is far from zero.
    const T* shift = xp;
    std::vector<double> s1, s2;
    column_sums<T, W>(
        n, c,
        [&](int64_t r, T* __restrict a, T* __restrict b) {
          const T* __restrict row = xp + r * c;
          for (int64_t j = 0; j < (W ? W : c); ++j) {
            const T d = row[j] - shift[j];
            a[j] += d;
            b[j] += d * d;
          }
        },
        s1, s2);
    std::vector<T> scale(c), offset(c);
    const T* w = weight.data_ptr<T>();
    const T* b = bias.data_ptr<T>();
    T* mp = mean.data_ptr<T>();
    T* vp = var.data_ptr<T>();
    for (int64_t j = 0; j < c; ++j) {
      const double m = s1[j] / static_cast<double>(n);
      const double v = std::max(s2[j] / static_cast<double>(n) - m * m, 0.0);
      const double mu = static_cast<double>(shift[j]) + m;
      mp[j] = static_cast<T>(mu);
      vp[j] = static_cast<T>(v);
      const double s = static_cast<double>(w[j]) / std::sqrt(v + eps);
      scale[j] = static_cast<T>(s);
      offset[j] = static_cast<T>(static_cast<double>(b[j]) - mu * s);
    }
    T* yp = y.data_ptr<T>();
    at::parallel_for(0, n, 2048, [&](int64_t begin, int64_t end) {
      const T* __restrict sc = scale.data();
      const T* __restrict of = offset.data();
      for (int64_t r = begin; r < end; ++r) {
        const T* __restrict row = xp + r * c;
        T* __restrict out = yp + r * c;
        if (relu) {
          for (int64_t j = 0; j < (W ? W : c); ++j) out[j] = std::max(row[j] * sc[j] + of[j], T(0));
        } else {
          for (int64_t j = 0; j < (W ? W : c); ++j) out[j] = row[j] * sc[j] + of[j];
        }
      }
    });
   });
  });
  return {y, mean, var};
}

std::tuple<at::Tensor, at::Tensor, at::Tensor> batch_norm_relu_backward_cpu(
    const at::Tensor& grad_in, const at::Tensor& features_in, const at::Tensor& output_in, const at::Tensor& weight_in,
    const at::Tensor& mean_in, const at::Tensor& var_in, double eps, bool relu, std::array<bool, 3> mask) {
  const char* op = "batch_norm_relu_backward";
  detail::check_shape(features_in, op, "features", 2, -1, -1, "[N, C]");
  detail::check_floating(features_in, op, "features");
  TORCH_CHECK(grad_in.sizes() == features_in.sizes() && output_in.sizes() == features_in.sizes(),
              "stal3d::batch_norm_relu_backward: grad_out ", grad_in.sizes(), " and output ", output_in.sizes(),
              " must have the shape of features ", features_in.sizes());
  detail::check_same_dtype(features_in, "features", grad_in, "grad_out", op);
  detail::check_same_dtype(features_in, "features", output_in, "output", op);
  check_params(features_in, weight_in, op, "weight");
  check_params(features_in, mean_in, op, "mean");
  check_params(features_in, var_in, op, "var");
  const int64_t n = features_in.size(0), c = features_in.size(1);
  const at::Tensor dy = grad_in.contiguous(), x = features_in.contiguous(), y = output_in.contiguous(),
                   weight = weight_in.contiguous(), mean = mean_in.contiguous(), var = var_in.contiguous();
  at::Tensor grad_x, grad_w, grad_b;
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "batch_norm_relu", [&] {
   with_width(c, [&](auto width) {
    constexpr int64_t W = decltype(width)::value;
    using T = scalar_t;
    const T* dyp = dy.data_ptr<T>();
    const T* xp = x.data_ptr<T>();
    const T* yp = y.data_ptr<T>();
    const T* mp = mean.data_ptr<T>();
    // g = dY where the ReLU passed it, sums of g and of g (x - mean).
    std::vector<double> sg, sgx;
    column_sums<T, W>(
        n, c,
        [&](int64_t r, T* __restrict a, T* __restrict b) {
          const T* __restrict d = dyp + r * c;
          const T* __restrict xr = xp + r * c;
          const T* __restrict yr = yp + r * c;
          const T* __restrict m = mp;
          for (int64_t j = 0; j < (W ? W : c); ++j) {
            const T g = (!relu || yr[j] > T(0)) ? d[j] : T(0);
            a[j] += g;
            b[j] += g * (xr[j] - m[j]);
          }
        },
        sg, sgx);
    const T* w = weight.data_ptr<T>();
    const T* vp = var.data_ptr<T>();
    std::vector<double> invstd(c);
    for (int64_t j = 0; j < c; ++j) invstd[j] = 1.0 / std::sqrt(static_cast<double>(vp[j]) + eps);
    if (mask[1]) {
      grad_w = at::empty({c}, x.options());
      for (int64_t j = 0; j < c; ++j) grad_w.data_ptr<T>()[j] = static_cast<T>(sgx[j] * invstd[j]);
    }
    if (mask[2]) {
      grad_b = at::empty({c}, x.options());
      for (int64_t j = 0; j < c; ++j) grad_b.data_ptr<T>()[j] = static_cast<T>(sg[j]);
    }
    if (!mask[0]) return;
    // dX = w istd (g - sum g / n - (x - mean) istd^2 sum g (x - mean) / n)
    //    = a g + b (x - mean) + e per column.
    std::vector<T> ka(c), kb(c), ke(c);
    for (int64_t j = 0; j < c; ++j) {
      const double a = static_cast<double>(w[j]) * invstd[j];
      ka[j] = static_cast<T>(a);
      kb[j] = static_cast<T>(-a * invstd[j] * invstd[j] * sgx[j] / static_cast<double>(n));
      ke[j] = static_cast<T>(-a * sg[j] / static_cast<double>(n));
    }
    grad_x = at::empty_like(x);
    T* gx = grad_x.data_ptr<T>();
    at::parallel_for(0, n, 2048, [&](int64_t begin, int64_t end) {
      const T* __restrict a = ka.data();
      const T* __restrict b = kb.data();
      const T* __restrict e = ke.data();
      const T* __restrict m = mp;
      for (int64_t r = begin; r < end; ++r) {
        const T* __restrict d = dyp + r * c;
        const T* __restrict xr = xp + r * c;
        const T* __restrict yr = yp + r * c;
        T* __restrict out = gx + r * c;
        for (int64_t j = 0; j < (W ? W : c); ++j) {
          const T g = (!relu || yr[j] > T(0)) ? d[j] : T(0);
          out[j] = a[j] * g + b[j] * (xr[j] - m[j]) + e[j];
        }
      }
    });
   });
  });
  return {grad_x, grad_w, grad_b};
}

}  // namespace

TORCH_LIBRARY_IMPL(stal3d, CPU, m) {
  m.impl("batch_norm_relu", &batch_norm_relu_cpu);
  m.impl("batch_norm_relu_backward", &batch_norm_relu_backward_cpu);
}

}  // namespace stal3d::ops
