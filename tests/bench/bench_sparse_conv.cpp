// Sparse-convolution figures: VoxelBackBone8x on the real KITTI frame (wedge x > 0, |y| < x,
// OpenPCDet KITTI voxelization -> 22,490 voxels, mean-VFE features), the inputs on which spconv
// 1.2.1's CPU build was measured.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <dnnl.h>
#include <torch/utils.h>

#include <iostream>

#include "bench_groups.h"
#include "bench_util.h"
#include "gemm_peak.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/modules/backbones_3d/voxel_backbone8x.h"
#include "stal3d/modules/common/precision.h"
#include "stal3d/ops/cpu_features.h"
#include "stal3d/ops/ops.h"

namespace stal3d::bench {
namespace {

struct Level {
  std::vector<int64_t> kernel, stride, padding;
  bool subm;
};

// The 8 rulebooks of VoxelBackBone8x in build order; strided ones move to the next level.
const std::vector<Level> kRulebooks = {
    {{3, 3, 3}, {1, 1, 1}, {1, 1, 1}, true},  {{3, 3, 3}, {2, 2, 2}, {1, 1, 1}, false},
    {{3, 3, 3}, {1, 1, 1}, {1, 1, 1}, true},  {{3, 3, 3}, {2, 2, 2}, {1, 1, 1}, false},
    {{3, 3, 3}, {1, 1, 1}, {1, 1, 1}, true},  {{3, 3, 3}, {2, 2, 2}, {0, 1, 1}, false},
    {{3, 3, 3}, {1, 1, 1}, {1, 1, 1}, true},  {{3, 1, 1}, {2, 1, 1}, {0, 0, 0}, false}};

void build_all_rulebooks(const at::Tensor& indices, std::vector<int64_t> shape, std::vector<int64_t>* pairs) {
  at::Tensor sites = indices;
  for (const Level& l : kRulebooks) {
    auto [out, in_rows, out_rows, splits] =
        ops::sparse_conv_rulebook(sites, shape, 1, l.kernel, l.stride, l.padding, {1, 1, 1}, l.subm);
    if (pairs) pairs->push_back(in_rows.numel() + (l.subm ? sites.size(0) : 0));
    if (!l.subm) {
      shape = ops::sparse_conv_output_shape(shape, l.kernel, l.stride, l.padding, {1, 1, 1});
      sites = out;
    }
  }
}

}  // namespace

void bench_sparse_conv(Report& report, const std::string& frame) {
  const at::Tensor points = io::load_points_bin(frame, 4);
  const at::Tensor x = points.select(1, 0), y = points.select(1, 1);
  const at::Tensor wedge = points.index({(x > 0) & (y.abs() < x)}).contiguous();
  auto [voxels, coords, num] = ops::voxelize(wedge, {0.05, 0.05, 0.1}, {0, -40, -3, 70.4, 40, 1}, 5, 40000);
  const at::Tensor features = ops::mean_vfe(voxels, num);
  const at::Tensor bzyx = at::cat({at::zeros({coords.size(0), 1}, at::kInt), coords}, 1);
  const std::vector<int64_t> shape{41, 1600, 1408};
  const nn::SparseTensor input = nn::SparseTensor::from_unsorted(features, bzyx, shape, 1);
  std::cerr << "# sparse conv: " << input.num_active() << " voxels, sparse shape [41, 1600, 1408]\n";

  // FLOPs from the rulebooks: 2 x pairs x Cin x Cout per layer (subm pairs include the centre).
  std::vector<int64_t> pairs;
  build_all_rulebooks(input.indices, shape, &pairs);
  // {layers using the rulebook, Cin, Cout}; subm1 also serves conv1 (16 -> 16), added below.
  const double layer_cin_cout[8][3] = {
      {1, 4, 16}, {1, 16, 32}, {2, 32, 32}, {1, 32, 64}, {2, 64, 64}, {1, 64, 64}, {2, 64, 64}, {1, 64, 128}};
  double gflop = 2.0 * pairs[0] * 16 * 16 / 1e9;  // conv1 shares subm1 with conv_input
  for (int i = 0; i < 8; ++i)
    gflop += 2.0 * pairs[i] * layer_cin_cout[i][0] * layer_cin_cout[i][1] * layer_cin_cout[i][2] / 1e9;

  const double rulebook_ms = median_ms([&] { build_all_rulebooks(input.indices, shape, nullptr); });
  nn::VoxelBackBone8x net(nn::VoxelBackBone8xOptions(4, shape));
  net->eval();
  auto fresh = [&] {
    nn::SparseTensor t = input;
    t.rulebooks = std::make_shared<nn::RulebookCache>();
    return t;
  };
  const double forward_ms = median_ms([&] {
    torch::NoGradGuard no_grad;
    net->forward(fresh());
  });
  net->train();
  const double train_ms = median_ms([&] {
    nn::SparseTensor out = net->forward(fresh());
    out.features.sum().backward();
    for (auto& p : net->parameters()) p.mutable_grad().reset();
  });
  const double peak = gemm_peak_gflops(at::kFloat);
  const double achieved = gflop / (forward_ms * 1e-3);
  std::cerr << "# sparse conv: " << gflop << " GFLOP per forward, dense 2048^3 sgemm " << peak << " GF/s\n";
  report.add("voxel_backbone8x_rulebooks_8", rulebook_ms, "ms", 10);
  report.add("voxel_backbone8x_forward", forward_ms, "ms", 40);
  report.add("voxel_backbone8x_forward_backward", train_ms, "ms", 120);
  report.add("voxel_backbone8x_forward_gflops", achieved, "GF/s", 0.0);
  report.add("voxel_backbone8x_fraction_of_dense_gemm", 100.0 * achieved / peak, "%", 35);
  // spconv 1.2.1 is not rerun here (it needs CUDA-era Python builds): its times are stored, measured
  // side by side with this code on this machine's kind: 238 / 576 ms (forward / forward+backward)
  // at 2 threads, 212 / 563 ms at 1. The figure's name says the reference is stored.
  const bool one_thread = at::get_num_threads() == 1;
  const double spconv_forward_ms = one_thread ? 212.0 : 238.0, spconv_train_ms = one_thread ? 563.0 : 576.0;
  std::cerr << "# sparse conv: spconv 1.2.1 reference (stored, this machine's kind, " << (one_thread ? 1 : 2)
            << " threads): " << spconv_forward_ms << " / " << spconv_train_ms << " ms\n";
  report.add("voxel_backbone8x_speedup_vs_stored_spconv121_forward", spconv_forward_ms / forward_ms, "x", 4.5);
  report.add("voxel_backbone8x_speedup_vs_stored_spconv121_train", spconv_train_ms / train_ms, "x", 4.5);

  // The same network with its products in BF16 (the AVX512-BF16 tiles), against the BF16 GEMM peak.
  if (ops::cpu_has_avx512_bf16()) {
    net->eval();
    const double forward_bf16_ms = median_ms([&] {
      torch::NoGradGuard no_grad;
      nn::LowerPrecisionScope bf16(nn::Precision::kBFloat16);
      net->forward(fresh());
    });
    net->train();
    const double train_bf16_ms = median_ms([&] {
      nn::SparseTensor out;
      {
        nn::LowerPrecisionScope bf16(nn::Precision::kBFloat16);
        out = net->forward(fresh());
      }
      out.features.sum().backward();
      for (auto& p : net->parameters()) p.mutable_grad().reset();
    });
    const double peak_bf16 = gemm_peak_gflops(at::kBFloat16);
    std::cerr << "# sparse conv: dense 2048^3 BF16 GEMM " << peak_bf16 << " GF/s\n";
    report.add("voxel_backbone8x_forward_bf16", forward_bf16_ms, "ms", 20);
    report.add("voxel_backbone8x_forward_bf16_speedup", forward_ms / forward_bf16_ms, "x", 1.65);
    report.add("voxel_backbone8x_forward_backward_bf16", train_bf16_ms, "ms", 73);
    report.add("voxel_backbone8x_forward_backward_bf16_speedup", train_ms / train_bf16_ms, "x", 1.65);
    report.add("voxel_backbone8x_bf16_fraction_of_bf16_gemm", 100.0 * gflop / (forward_bf16_ms * 1e-3) / peak_bf16,
               "%", 35);
  } else {
    std::cerr << "# sparse conv: no AVX512-BF16 on this CPU (" << ops::cpu_feature_summary() << "): FP32 only\n";
  }

  // Dense conv3d on a window small enough to fit, same active sites: one subm 16 -> 16 layer.
  const at::Tensor c = input.indices;
  const at::Tensor in_window = (c.select(1, 2) >= 700) & (c.select(1, 2) < 828) & (c.select(1, 3) < 128);
  const at::Tensor sel = in_window.nonzero().squeeze(1);
  at::Tensor win = c.index_select(0, sel).clone();
  win.select(1, 2).sub_(700);
  const std::vector<int64_t> wshape{41, 128, 128};
  const at::Tensor wf = at::randn({win.size(0), 16});
  const at::Tensor w = at::randn({16, 3, 3, 3, 16});
  const double sparse_ms = median_ms([&] {
    auto [o, i, r, s] = ops::sparse_conv_rulebook(win, wshape, 1, {3, 3, 3}, {1, 1, 1}, {1, 1, 1}, {1, 1, 1}, true);
    ops::sparse_conv(wf, w, i, r, s, o.size(0), true);
  });
  nn::SparseTensor ws;
  ws.features = wf;
  ws.indices = win;
  ws.spatial_shape = wshape;
  const at::Tensor dense = ws.to_dense().contiguous();
  const at::Tensor dw = w.permute({0, 4, 1, 2, 3}).contiguous();
  const double dense_ms = median_ms([&] { at::conv3d(dense, dw, {}, 1, 1); }, 5, 1);
  std::cerr << "# dense comparison: " << win.size(0) << " active of " << 41 * 128 * 128 << " cells\n";
  report.add("subm_conv_16x16_speedup_vs_dense_conv3d", dense_ms / sparse_ms, "x", 10);
}

}  // namespace stal3d::bench
