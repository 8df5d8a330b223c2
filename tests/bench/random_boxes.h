#pragma once
// The random box sets on which OpenPCDet's and mmcv's IoU and NMS were measured: the same
// distributions, drawn with std::mt19937_64 instead of numpy's PCG64 stream.

#include <ATen/ATen.h>

#include <cmath>
#include <random>
#include <vector>

namespace stal3d::bench {

inline at::Tensor random_boxes(int64_t n, uint64_t seed, bool clustered) {
  constexpr double kPi = 3.14159265358979323846;
  std::mt19937_64 rng(seed);
  auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
  std::vector<double> cx(10), cy(10);
  if (clustered) {
    std::mt19937_64 centres(0);
    for (auto& v : cx) v = std::uniform_real_distribution<double>(5, 65)(centres);
    for (auto& v : cy) v = std::uniform_real_distribution<double>(-35, 35)(centres);
  }
  std::normal_distribution<double> spread(0.0, 1.5);
  at::Tensor boxes = at::empty({n, 7}, at::kFloat);
  float* b = boxes.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    double x, y;
    if (clustered) {
      const int c = std::uniform_int_distribution<int>(0, 9)(rng);
      x = cx[c] + spread(rng);
      y = cy[c] + spread(rng);
    } else {
      x = uniform(0, 70.4);
      y = uniform(-40, 40);
    }
    const double v[7] = {x, y, uniform(-3, 1), uniform(1, 5), uniform(0.5, 2.5), uniform(1, 2),
                         uniform(-kPi, kPi)};
    for (int k = 0; k < 7; ++k) b[7 * i + k] = static_cast<float>(v[k]);
  }
  return boxes;
}

}  // namespace stal3d::bench
