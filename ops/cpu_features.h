#pragma once
// What this CPU can run at speed, read once at run time (CPUID plus the OS's XSAVE support),
// so that a build made on one machine picks its paths on another.

namespace stal3d::ops {

// AVX512-BF16 (vdpbf16ps): the BF16 dot products that double the FP32 FMA work per cycle.
// Without them oneDNN still computes BF16, but by conversion, slower than FP32.
bool cpu_has_avx512_bf16();

// "avx512_bf16 avx512f" style list of the features above that this CPU has, for logs and errors.
const char* cpu_feature_summary();

}  // namespace stal3d::ops
