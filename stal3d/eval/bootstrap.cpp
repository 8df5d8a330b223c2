#include "stal3d/eval/bootstrap.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace stal3d::eval {
namespace {

std::array<double, 2> moderate_ap(const EvalResult& r, const BootstrapOptions& o) {
  const ClassResult& c = r.get(o.cls, o.overlap_set);
  return {c.ap_r40[kMetricBev][o.difficulty], c.ap_r40[kMetric3d][o.difficulty]};
}

}  // namespace

std::vector<std::vector<int64_t>> bootstrap_draws(int64_t n, int resamples, std::uint64_t seed) {
  TORCH_CHECK(n > 0, "bootstrap: no frames to draw from");
  TORCH_CHECK(resamples > 0, "bootstrap: expected at least one resample, got ", resamples);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int64_t> pick(0, n - 1);
  std::vector<std::vector<int64_t>> draws(static_cast<size_t>(resamples), std::vector<int64_t>(static_cast<size_t>(n)));
  for (auto& d : draws)
    for (auto& i : d) i = pick(rng);
  return draws;
}

Spread spread_of(std::vector<double> s) {
  Spread out;
  if (s.empty()) return out;
  std::sort(s.begin(), s.end());
  const auto quantile = [&](double q) {
    const double at = q * static_cast<double>(s.size() - 1);
    const auto i = static_cast<size_t>(std::floor(at));
    const size_t j = std::min(i + 1, s.size() - 1);
    return s[i] + (at - static_cast<double>(i)) * (s[j] - s[i]);
  };
  out.lo = quantile(0.025);
  out.hi = quantile(0.975);
  if (s.size() > 1) {
    double mean = 0, ss = 0;
    for (const double v : s) mean += v;
    mean /= static_cast<double>(s.size());
    for (const double v : s) ss += (v - mean) * (v - mean);
    out.sd = std::sqrt(ss / static_cast<double>(s.size() - 1));
  }
  return out;
}

std::array<Spread, 2> BootstrapResult::spread(size_t k) const {
  return {spread_of(samples.at(k)[0]), spread_of(samples.at(k)[1])};
}

std::array<Spread, 2> BootstrapResult::difference_spread(size_t k) const {
  std::array<Spread, 2> out;
  for (int m = 0; m < 2; ++m) {
    std::vector<double> d(samples.at(k)[m].size());
    for (size_t i = 0; i < d.size(); ++i) d[i] = samples[k][m][i] - samples[0][m][i];
    out[m] = spread_of(d);
  }
  return out;
}

BootstrapResult bootstrap_ap(const std::vector<data::FrameAnnotations>& gt, const std::vector<Predictions>& preds,
                             const EvalOptions& base, const BootstrapOptions& o) {
  TORCH_CHECK(!preds.empty(), "bootstrap: no prediction sets");
  TORCH_CHECK(o.difficulty >= 0 && o.difficulty < 3, "bootstrap: difficulty must be 0, 1 or 2, got ", o.difficulty);
  EvalOptions eo = base;
  eo.classes = {o.cls};
  eo.compute_aos = false;
  BootstrapResult r;
  r.num_frames = static_cast<int64_t>(gt.size());
  r.options = o;
  for (const Predictions& p : preds) r.ap.push_back(moderate_ap(evaluate_kitti(gt, p, eo), o));
  r.samples.resize(preds.size());
  // A frame drawn k times enters k times, each copy under its own id.
  std::vector<data::FrameAnnotations> drawn(gt.size());
  for (const std::vector<int64_t>& draw : bootstrap_draws(r.num_frames, o.resamples, o.seed)) {
    for (size_t k = 0; k < draw.size(); ++k) {
      drawn[k] = gt[static_cast<size_t>(draw[k])];
      drawn[k].frame_id += "#" + std::to_string(k);
    }
    for (size_t s = 0; s < preds.size(); ++s) {
      Predictions p;
      for (size_t k = 0; k < draw.size(); ++k) {
        const auto it = preds[s].find(gt[static_cast<size_t>(draw[k])].frame_id);
        if (it != preds[s].end()) p.emplace(drawn[k].frame_id, it->second);
      }
      const auto ap = moderate_ap(evaluate_kitti(drawn, p, eo), o);
      r.samples[s][0].push_back(ap[0]);
      r.samples[s][1].push_back(ap[1]);
    }
  }
  return r;
}

}  // namespace stal3d::eval
