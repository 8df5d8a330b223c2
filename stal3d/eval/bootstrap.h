#pragma once
// The frame bootstrap of a KITTI AP: how much of an AP, or of the difference between detectors'
// APs on the same test set, comes from which frames happen to be in it. Each resample draws as
// many frames as the set has, with replacement, and evaluates every prediction set on that same
// draw (a paired bootstrap): the spread of a difference then leaves out what the detectors share,
// which is what a paired comparison of two runs on one test set needs. Only the test set's sampling
// is measured; the training's own randomness (seeds) is not in it.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "stal3d/data/kitti_label.h"
#include "stal3d/eval/kitti_eval.h"

namespace stal3d::eval {

struct BootstrapOptions {
  int resamples = 200;
  std::uint64_t seed = 0;
  std::string cls = "Car";
  int overlap_set = kStrict;
  int difficulty = 1;  // moderate
};

// The frame indices of each resample: `resamples` draws of n indices in [0, n), with replacement,
// from `seed` (the same seed, the same draws).
std::vector<std::vector<int64_t>> bootstrap_draws(int64_t n, int resamples, std::uint64_t seed);

// Sample standard deviation and the 2.5 / 97.5 % quantiles (linear between order statistics).
struct Spread {
  double sd = 0, lo = 0, hi = 0;
};
Spread spread_of(std::vector<double> samples);

// [prediction set][0 = BEV, 1 = 3-D]: R40 AP on the full set, and its value on each resample.
struct BootstrapResult {
  int64_t num_frames = 0;
  BootstrapOptions options;
  std::vector<std::array<double, 2>> ap;
  std::vector<std::array<std::vector<double>, 2>> samples;
  // Set k's difference to set 0 (k - 0) on the full set and its spread over the same resamples;
  // entry 0 is zero.
  std::array<double, 2> difference(size_t k) const { return {ap[k][0] - ap[0][0], ap[k][1] - ap[0][1]}; }
  std::array<Spread, 2> spread(size_t k) const;
  std::array<Spread, 2> difference_spread(size_t k) const;
};

// Every prediction set is evaluated on the same ground truth and the same draws. Prediction frames
// outside `gt` are an error, as in evaluate_kitti. `base` gives the overlaps and the GT height rule;
// the class is options.cls alone and AOS is not computed.
BootstrapResult bootstrap_ap(const std::vector<data::FrameAnnotations>& gt, const std::vector<Predictions>& preds,
                             const EvalOptions& base, const BootstrapOptions& options);

}  // namespace stal3d::eval
