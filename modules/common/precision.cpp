#include "stal3d/modules/common/precision.h"

#include <ATen/autocast_mode.h>
#include <c10/util/Exception.h>

#include "stal3d/ops/cpu_features.h"

namespace stal3d::nn {

Precision parse_precision(const std::string& name, const std::string& field) {
  if (name == "fp32") return Precision::kFloat32;
  if (name == "bf16") return Precision::kBFloat16;
  TORCH_CHECK(false, field, ": expected \"fp32\" or \"bf16\", got \"", name, "\"");
}

const char* precision_name(Precision precision) { return precision == Precision::kBFloat16 ? "bf16" : "fp32"; }

void check_precision_supported(Precision precision, bool cpu_has_bf16) {
  TORCH_CHECK(precision != Precision::kBFloat16 || cpu_has_bf16,
              "precision bf16 needs a CPU with AVX512-BF16 (this one has: ", ops::cpu_feature_summary(),
              "); without it BF16 runs slower than fp32, so use precision fp32");
}

void check_precision_supported(Precision precision) {
  check_precision_supported(precision, ops::cpu_has_avx512_bf16());
}

LowerPrecisionScope::LowerPrecisionScope(Precision precision) {
  if (precision != Precision::kBFloat16) return;
  active_ = true;
  previous_enabled_ = at::autocast::is_cpu_enabled();
  previous_dtype_ = at::autocast::get_autocast_cpu_dtype();
  at::autocast::set_cpu_enabled(true);
  at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
  at::autocast::increment_nesting();
}

LowerPrecisionScope::~LowerPrecisionScope() {
  if (!active_) return;
  // The cache holds the BF16 copies of the weights made in this scope; stale after an optimizer step.
  if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
  at::autocast::set_cpu_enabled(previous_enabled_);
  at::autocast::set_autocast_cpu_dtype(previous_dtype_);
}

bool bf16_autocast_active() {
  return at::autocast::is_cpu_enabled() && at::autocast::get_autocast_cpu_dtype() == at::kBFloat16;
}

}  // namespace stal3d::nn
