// BF16 precision (modules/common/precision.h): the setting's names and CPU check, the autocast
// scope, and each dense layer type in BF16 against the same layer in FP32, forward and both
// gradients (input and weight).
//
// Error model behind the bounds: BF16 keeps 8 significant bits, so rounding an input or an output
// costs at most 2^-9 (0.2 %) relatively; a dot product of rounded inputs accumulated in FP32 has a
// normwise relative error of about 2^-8 (0.4 %) on random data. One convolution therefore stays
// within 1 % of FP32 (normwise); BatchNorm, which only rounds its input and output, within 0.5 %;
// a stack of convolutions with BatchNorm between them adds the layers' errors in quadrature
// (BatchNorm renormalises, so they do not compound): 3 % for the small backbone below.
// Gradients through ReLU are another matter: its derivative is a step, and an activation that
// rounding moves across zero takes its whole gradient with it. The gradients of a ReLU network in
// BF16 differ from FP32 by about the square root of the share of activations within rounding
// distance of zero, measured here at 3.4 % after one conv + BN + ReLU (0.3 % without the ReLU), and
// compounding along the path: 20 % for the five ReLU layers of the backbone below. A wrong BF16
// kernel or a wrong channel order gives errors of order 100 %.
#include <ATen/ATen.h>
#include <ATen/autocast_mode.h>
#include <gtest/gtest.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>

#include "stal3d/modules/backbones_2d/base_bev_backbone.h"
#include "stal3d/modules/common/precision.h"
#include "stal3d/ops/cpu_features.h"
#include "support.h"

namespace stal3d::test {
namespace {

double relative_error(const at::Tensor& got, const at::Tensor& want) {
  return ((got.to(at::kDouble) - want.to(at::kDouble)).norm() / want.to(at::kDouble).norm()).item<double>();
}

TEST(Precision, NamesRoundTripAndBadNamesNameTheField) {
  EXPECT_EQ(nn::parse_precision("fp32", "x"), nn::Precision::kFloat32);
  EXPECT_EQ(nn::parse_precision("bf16", "x"), nn::Precision::kBFloat16);
  for (nn::Precision p : {nn::Precision::kFloat32, nn::Precision::kBFloat16})
    EXPECT_EQ(nn::parse_precision(nn::precision_name(p), "x"), p);
  STAL3D_EXPECT_THROWS_WITH(nn::parse_precision("fp16", "run.json: precision"),
                            "run.json: precision: expected \"fp32\" or \"bf16\", got \"fp16\"");
}

TEST(Precision, Bf16IsRefusedOnACpuWithoutAvx512Bf16) {
  EXPECT_NO_THROW(nn::check_precision_supported(nn::Precision::kFloat32, false));
  EXPECT_NO_THROW(nn::check_precision_supported(nn::Precision::kBFloat16, true));
  STAL3D_EXPECT_THROWS_WITH(nn::check_precision_supported(nn::Precision::kBFloat16, false), "AVX512-BF16");
  // Without the flag, this CPU's own answer decides.
  if (ops::cpu_has_avx512_bf16())
    EXPECT_NO_THROW(nn::check_precision_supported(nn::Precision::kBFloat16));
  else
    STAL3D_EXPECT_THROWS_WITH(nn::check_precision_supported(nn::Precision::kBFloat16), "AVX512-BF16");
}

TEST(Precision, ScopeLowersConvolutionsAndRestoresTheAutocastState) {
  ASSERT_FALSE(at::autocast::is_cpu_enabled());
  const at::Tensor x = at::randn({1, 4, 6, 6}), w = at::randn({4, 4, 3, 3});
  {
    nn::LowerPrecisionScope fp32(nn::Precision::kFloat32);
    EXPECT_FALSE(nn::bf16_autocast_active());
    EXPECT_EQ(at::conv2d(x, w).scalar_type(), at::kFloat);
  }
  {
    nn::LowerPrecisionScope bf16(nn::Precision::kBFloat16);
    EXPECT_TRUE(nn::bf16_autocast_active());
    EXPECT_EQ(at::conv2d(x, w).scalar_type(), at::kBFloat16);
    {
      nn::LowerPrecisionScope inner(nn::Precision::kBFloat16);
      EXPECT_TRUE(nn::bf16_autocast_active());
    }
    EXPECT_TRUE(nn::bf16_autocast_active()) << "an inner scope's exit keeps the outer one";
    {
      nn::LowerPrecisionScope fp32(nn::Precision::kFloat32);
      EXPECT_TRUE(nn::bf16_autocast_active()) << "fp32 does not switch an outer scope off";
    }
  }
  EXPECT_FALSE(at::autocast::is_cpu_enabled());
  EXPECT_EQ(at::conv2d(x, w).scalar_type(), at::kFloat);
}

// FP32 and BF16 forward + backward of `run` from the same input and weights; returns the relative
// errors of the output, the input gradient and every weight gradient (worst).
struct Errors {
  double out = 0, grad_input = 0, grad_weight = 0;
};

// `bf16_output`: the dtype the module hands on under BF16.
template <typename Module, typename Run>
Errors compare_precisions(Module& module, const at::Tensor& input, Run run,
                          at::ScalarType bf16_output = at::kBFloat16) {
  at::Tensor out[2], gin[2];
  std::vector<at::Tensor> gw[2];
  const at::Tensor upstream = at::randn_like(run(module, input).detach());
  for (int bf16 = 0; bf16 < 2; ++bf16) {
    module->zero_grad();
    const at::Tensor x = input.detach().clone().requires_grad_(true);
    at::Tensor y;
    {
      nn::LowerPrecisionScope scope(bf16 ? nn::Precision::kBFloat16 : nn::Precision::kFloat32);
      y = run(module, x);
    }
    EXPECT_EQ(y.scalar_type(), bf16 ? bf16_output : at::kFloat);
    (y.to(at::kFloat) * upstream).sum().backward();
    out[bf16] = y.detach().to(at::kFloat);
    gin[bf16] = x.grad();
    for (const auto& p : module->parameters()) {
      EXPECT_EQ(p.scalar_type(), at::kFloat) << "weights stay FP32";
      EXPECT_EQ(p.grad().scalar_type(), at::kFloat) << "their gradients too";
      gw[bf16].push_back(p.grad().clone());
    }
  }
  Errors e;
  e.out = relative_error(out[1], out[0]);
  e.grad_input = relative_error(gin[1], gin[0]);
  for (size_t i = 0; i < gw[0].size(); ++i) e.grad_weight = std::max(e.grad_weight, relative_error(gw[1][i], gw[0][i]));
  return e;
}

TEST(Precision, Conv3x3InBf16IsWithinOnePercentOfFp32) {
  at::manual_seed(0);
  torch::nn::Conv2d conv(torch::nn::Conv2dOptions(64, 64, 3).padding(1).bias(false));
  const at::Tensor x = at::randn({2, 64, 20, 18});
  const Errors e = compare_precisions(conv, x, [](auto& m, const at::Tensor& in) { return m->forward(in); });
  EXPECT_LT(e.out, 0.01);
  EXPECT_LT(e.grad_input, 0.01);
  EXPECT_LT(e.grad_weight, 0.01);
  EXPECT_GT(e.out, 1e-5) << "the BF16 path really ran in BF16";
}

TEST(Precision, BatchNormOnBf16InputIsWithinHalfAPercentAndKeepsFp32Statistics) {
  at::manual_seed(0);
  torch::nn::BatchNorm2d bn(torch::nn::BatchNorm2dOptions(16).eps(1e-3).momentum(0.1));
  bn->train();
  // BF16 input to BatchNorm comes from a BF16 convolution; the FP32 reference sees the same values.
  const at::Tensor x = (at::randn({2, 16, 12, 12}) * 3 + 1).to(at::kBFloat16).to(at::kFloat);
  at::Tensor out[2], gin[2], mean[2];
  for (int bf16 = 0; bf16 < 2; ++bf16) {
    bn->running_mean.zero_();
    bn->running_var.fill_(1);
    bn->zero_grad();
    const at::Tensor in = (bf16 ? x.to(at::kBFloat16) : x).detach().requires_grad_(true);
    const at::Tensor y = bn->forward(in);
    EXPECT_EQ(y.scalar_type(), in.scalar_type());
    (y.to(at::kFloat) * at::arange(y.numel()).reshape(y.sizes()).remainder(7)).sum().backward();
    out[bf16] = y.detach().to(at::kFloat);
    gin[bf16] = in.grad().to(at::kFloat);
    mean[bf16] = bn->running_mean.clone();
    EXPECT_EQ(bn->running_mean.scalar_type(), at::kFloat);
    EXPECT_EQ(bn->running_var.scalar_type(), at::kFloat);
  }
  EXPECT_LT(relative_error(out[1], out[0]), 0.005);
  EXPECT_LT(relative_error(gin[1], gin[0]), 0.01);
  EXPECT_LT(relative_error(mean[1], mean[0]), 1e-4) << "statistics accumulate in FP32";
}

// The BEV backbone takes its BF16 transposed convolutions as 1x1 convolutions + pixel shuffle:
// a wrong channel order there would be an O(1) error, not a rounding one.
TEST(Precision, BevBackboneInBf16IsWithinThreePercentOfFp32) {
  at::manual_seed(0);
  nn::BaseBEVBackbone bev(nn::BaseBEVBackboneOptions(32)
                              .layer_nums({1, 1})
                              .layer_strides({1, 2})
                              .num_filters({32, 64})
                              .upsample_strides({1, 2})
                              .num_upsample_filters({32, 32}));
  bev->train();
  const at::Tensor x = at::randn({2, 32, 16, 20});
  // Its map leaves it as FP32 for the heads.
  const Errors e = compare_precisions(
      bev, x, [](auto& m, const at::Tensor& in) { return m->forward(in); }, at::kFloat);
  EXPECT_LT(e.out, 0.03);
  EXPECT_LT(e.grad_input, 0.2);
  EXPECT_LT(e.grad_weight, 0.2);
}

TEST(Precision, ReluGradientsDifferByTheShareOfActivationsNearZero) {
  at::manual_seed(0);
  torch::nn::Sequential without_relu(torch::nn::Conv2d(torch::nn::Conv2dOptions(32, 32, 3).padding(1).bias(false)),
                                     torch::nn::BatchNorm2d(torch::nn::BatchNorm2dOptions(32).eps(1e-3)));
  torch::nn::Sequential with_relu(torch::nn::Conv2d(torch::nn::Conv2dOptions(32, 32, 3).padding(1).bias(false)),
                                  torch::nn::BatchNorm2d(torch::nn::BatchNorm2dOptions(32).eps(1e-3)),
                                  torch::nn::ReLU());
  const at::Tensor x = at::randn({2, 32, 16, 20});
  auto run = [](auto& m, const at::Tensor& in) { return m->forward(in); };
  const Errors plain = compare_precisions(without_relu, x, run);
  const Errors relu = compare_precisions(with_relu, x, run);
  EXPECT_LT(plain.grad_input, 0.01);
  EXPECT_LT(relu.out, 0.01);
  EXPECT_GT(relu.grad_input, 3 * plain.grad_input) << "the step, not the arithmetic, dominates";
  EXPECT_LT(relu.grad_input, 0.08);
}

TEST(Precision, TransposedConvolutionWhoseKernelIsItsStrideKeepsItsShapeAndValues) {
  at::manual_seed(0);
  // One level, no 3x3 layers beyond the first: the output is deconv(relu(bn(conv(x)))) directly.
  nn::BaseBEVBackbone bev(nn::BaseBEVBackboneOptions(8)
                              .layer_nums({0})
                              .layer_strides({1})
                              .num_filters({16})
                              .upsample_strides({3})
                              .num_upsample_filters({8}));
  bev->eval();
  const at::Tensor x = at::randn({1, 8, 5, 7});
  torch::NoGradGuard no_grad;
  const at::Tensor want = bev->forward(x);
  at::Tensor got;
  {
    nn::LowerPrecisionScope bf16(nn::Precision::kBFloat16);
    got = bev->forward(x);
  }
  ASSERT_EQ(got.sizes(), want.sizes());
  EXPECT_EQ(got.sizes(), (at::IntArrayRef{1, 8, 15, 21}));
  EXPECT_LT(relative_error(got, want), 0.02);
}

}  // namespace
}  // namespace stal3d::test
