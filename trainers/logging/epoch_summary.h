#pragma once
// The per-epoch diagnostics of a run (the "epoch" records of metrics.jsonl): the share of steps
// whose gradient norm the clipping cut, and the epoch means of every step term (loss terms per
// domain, the domain classifier's accuracy per domain, RG_AL's disparities), so the adversarial
// terms can be read next to the detection terms without a step-by-step plot.
//   {"kind": "epoch", "stage": "adapt", "epoch": 3, "step": 600,
//    "diag/clip_fraction": 0.12, "diag/src/adv": 0.69, "diag/tgt/domain_acc": 0.55, ...}

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "stal3d/trainers/logging/metrics_log.h"

namespace stal3d::trainers {

class EpochSummary {
 public:
  // One optimizer step: its terms (as logged, without the "loss/" prefix) and whether clipping acted.
  void add(const std::map<std::string, double>& terms, bool clipped);
  // The record of the steps added since the last reset, then a reset; nothing when none was added.
  nlohmann::json take(const std::string& stage, int64_t epoch, int64_t step);
  int64_t steps() const { return steps_; }

 private:
  int64_t steps_ = 0, clipped_ = 0;
  std::map<std::string, double> sums_;
  std::map<std::string, int64_t> counts_;
};

}  // namespace stal3d::trainers
