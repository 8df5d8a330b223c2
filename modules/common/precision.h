#pragma once
// The arithmetic the detector's backbones run in. kBFloat16 runs the BEV backbone (most of the
// detector's FLOPs) under LibTorch's CPU autocast to BF16 (oneDNN's AVX512-BF16 kernels, FP32
// accumulation) and hands its map on as FP32, and the sparse backbone's convolutions with their
// products in BF16 (stal3d::sparse_conv's bf16 flag, set by the sparse modules inside the scope;
// features, sums and BatchNorm stay FP32). The weights, the optimizer state, BatchNorm's running
// statistics and everything numerically sensitive stay FP32: the losses, box decoding, IoU, NMS,
// the domain classifier, and the anchor head and IoU stage, whose 1x1 convolutions are ~2 % of the
// FLOPs but set the boxes' last centimetres (with them in BF16 too, the lite zoo's STAL3D model
// lost 0.56 AP_3D Car on 200 frames; with the BEV backbone alone it moved +0.10).
// Checkpoints do not depend on it: the weights are FP32 in either precision.
//
//   model->options.precision(nn::Precision::kBFloat16);   // or "precision": "bf16" in a config
//   { nn::LowerPrecisionScope bf16(nn::Precision::kBFloat16); y = conv->forward(x); }

#include <c10/core/ScalarType.h>

#include <string>

namespace stal3d::nn {

enum class Precision { kFloat32, kBFloat16 };

// "fp32" | "bf16"; anything else is an error naming `field` and the accepted names.
Precision parse_precision(const std::string& name, const std::string& field);
const char* precision_name(Precision precision);

// kBFloat16 needs AVX512-BF16: without it oneDNN converts instead of computing in BF16 and the run
// is slower than FP32, so it is refused with an error that says so (never a silent slowdown).
// `cpu_has_bf16` defaults to this CPU's answer.
void check_precision_supported(Precision precision, bool cpu_has_bf16);
void check_precision_supported(Precision precision);

// While alive and `precision` is kBFloat16: CPU autocast to BF16 on this thread. Restores the
// previous autocast state on exit and clears autocast's weight-cast cache when the outermost
// scope closes. kFloat32 leaves everything as it is (also inside an outer BF16 scope).
class LowerPrecisionScope {
 public:
  explicit LowerPrecisionScope(Precision precision);
  ~LowerPrecisionScope();
  LowerPrecisionScope(const LowerPrecisionScope&) = delete;
  LowerPrecisionScope& operator=(const LowerPrecisionScope&) = delete;

 private:
  bool active_ = false;
  bool previous_enabled_ = false;
  c10::ScalarType previous_dtype_ = c10::ScalarType::BFloat16;
};

// Whether the calling thread is inside an active BF16 scope (modules that pick a BF16-only path).
bool bf16_autocast_active();

}  // namespace stal3d::nn
