#include "stal3d/ops/cpu_features.h"

namespace stal3d::ops {

bool cpu_has_avx512_bf16() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bf16");
  return has;
#else
  return false;
#endif
}

const char* cpu_feature_summary() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (cpu_has_avx512_bf16()) return "avx512f avx512_bf16";
  if (__builtin_cpu_supports("avx512f")) return "avx512f (no avx512_bf16)";
  if (__builtin_cpu_supports("avx2")) return "avx2 (no avx512)";
  return "no avx2";
#else
  return "not x86-64";
#endif
}

}  // namespace stal3d::ops
