#include "ops/check.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>
#include <sstream>

namespace stal3d::ops::detail {
namespace {

std::string shape_string(const at::Tensor& t) {
  std::ostringstream s;
  s << t.sizes();
  return s.str();
}

template <typename T>
int64_t first_non_finite(const T* p, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    if (!std::isfinite(p[i])) return i;
  }
  return -1;
}

}  // namespace

void check_shape(const at::Tensor& t, const char* op, const char* name, int64_t rank,
                 int64_t width, int64_t min_width, const char* layout) {
  TORCH_CHECK(t.defined(), "stal3d::", op, ": ", name, " is an undefined tensor");
  TORCH_CHECK(t.device().is_cpu(), "stal3d::", op, ": ", name,
              " must be a CPU tensor, got device ", t.device());
  const char* expected = layout ? layout : "";
  TORCH_CHECK(t.dim() == rank, "stal3d::", op, ": ", name, " must be a ", rank, "-D tensor ",
              expected, ", got shape ", shape_string(t));
  if (width >= 0) {
    TORCH_CHECK(t.size(-1) == width, "stal3d::", op, ": ", name, " must have ", width,
                " columns ", expected, ", got shape ", shape_string(t));
  }
  if (min_width >= 0) {
    TORCH_CHECK(t.size(-1) >= min_width, "stal3d::", op, ": ", name, " must have at least ",
                min_width, " columns ", expected, ", got shape ", shape_string(t));
  }
}

void check_floating(const at::Tensor& t, const char* op, const char* name) {
  TORCH_CHECK(t.scalar_type() == at::kFloat || t.scalar_type() == at::kDouble, "stal3d::", op,
              ": ", name, " must be float32 or float64, got ", t.scalar_type());
}

void check_same_dtype(const at::Tensor& a, const char* name_a, const at::Tensor& b,
                      const char* name_b, const char* op) {
  TORCH_CHECK(a.scalar_type() == b.scalar_type(), "stal3d::", op, ": ", name_a, " and ", name_b,
              " must have the same dtype, got ", a.scalar_type(), " and ", b.scalar_type());
}

void check_finite(const at::Tensor& t, const char* op, const char* name) {
  if (t.numel() == 0) return;
  const at::Tensor c = t.contiguous();
  int64_t bad = -1;
  AT_DISPATCH_FLOATING_TYPES(c.scalar_type(), "check_finite", [&] {
    bad = first_non_finite(c.data_ptr<scalar_t>(), c.numel());
  });
  if (bad >= 0) {
    const int64_t row = c.dim() >= 2 ? bad / c.size(-1) : bad;
    TORCH_CHECK(false, "stal3d::", op, ": ", name, " must be finite, got a NaN or Inf in row ",
                row);
  }
}

void check_boxes(const at::Tensor& boxes, const char* op, const char* name) {
  check_shape(boxes, op, name, 2, 7, -1, "[N, 7] = (x, y, z, dx, dy, dz, heading)");
  check_floating(boxes, op, name);
  check_finite(boxes, op, name);
  if (boxes.size(0) == 0) return;
  const at::Tensor sizes = boxes.narrow(1, 3, 3);
  const at::Tensor negative = (sizes < 0).any(1);
  if (negative.any().item<bool>()) {
    const int64_t row = negative.nonzero()[0][0].item<int64_t>();
    TORCH_CHECK(false, "stal3d::", op, ": ", name,
                " must have non-negative sizes (dx, dy, dz), got a negative size in row ", row);
  }
}

}  // namespace stal3d::ops::detail
