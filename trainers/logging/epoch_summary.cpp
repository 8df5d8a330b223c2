#include "stal3d/trainers/logging/epoch_summary.h"

namespace stal3d::trainers {

void EpochSummary::add(const std::map<std::string, double>& terms, bool clipped) {
  ++steps_;
  if (clipped) ++clipped_;
  for (const auto& [name, value] : terms) {
    sums_[name] += value;
    ++counts_[name];
  }
}

nlohmann::json EpochSummary::take(const std::string& stage, int64_t epoch, int64_t step) {
  nlohmann::json r;
  if (steps_ > 0) {
    r = {{"kind", "epoch"}, {"stage", stage}, {"epoch", epoch}, {"step", step}, {"steps", steps_}};
    r[std::string(kDiagPrefix) + "clip_fraction"] = static_cast<double>(clipped_) / static_cast<double>(steps_);
    for (const auto& [name, sum] : sums_) r[std::string(kDiagPrefix) + name] = sum / static_cast<double>(counts_[name]);
  }
  steps_ = clipped_ = 0;
  sums_.clear();
  counts_.clear();
  return r;
}

}  // namespace stal3d::trainers
