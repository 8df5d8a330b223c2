#pragma once
// `metrics.jsonl`: one JSON object per line, appended and flushed line by line so a killed run
// loses at most the line being written. Every record has a string "kind":
//   {"kind": "step",  "step": 120, "epoch": 3, "lr": 0.0012, "loss/cls": 0.31, "loss/loc": 0.8, ...}
//   {"kind": "round", "round": 2, "step": 400, "epoch": 2, "pseudo/positive": 812, "pseudo/ignored": 140, ...}
//   {"kind": "eval",  "round": 2, "step": 400, "epoch": 2, "ap/Car_3d_moderate_r40": 61.2,
//                     "size/Car_dl": 0.31, ..., "centre/Car_dz": -0.05, "centre/Car_abs_dz": 0.16,
//                     "centre/Car_vertical_miss_share": 0.4}
//   {"kind": "epoch", "epoch": 3, "step": 600, "diag/clip_fraction": 0.1, "diag/src/adv": 0.69, ...}
// Round records also carry "pl_quality/" (precision / recall of the fresh labels and of the bank).
// plot_metrics (metrics_plots.h) draws the "loss/" terms of step records against "step", the
// "ap/", "size/" and "centre/" values of eval records, the "pseudo/" counts and "pl_quality/" values of round
// records against "round", and the "diag/" values of epoch records against "epoch".

#include <cstdint>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace stal3d::trainers {

inline constexpr const char* kLossPrefix = "loss/";
inline constexpr const char* kApPrefix = "ap/";
inline constexpr const char* kPseudoPrefix = "pseudo/";
inline constexpr const char* kQualityPrefix = "pl_quality/";
inline constexpr const char* kSizePrefix = "size/";
inline constexpr const char* kCentrePrefix = "centre/";  // the matched boxes' vertical fit (eval/box_errors.h)
inline constexpr const char* kDiagPrefix = "diag/";

class MetricsLog {
 public:
  // Opens `path` for appending (creating it and its folder).
  explicit MetricsLog(std::string path);

  // `record` must be an object with a string "kind"; written as one line and flushed.
  void append(const nlohmann::json& record);

  // For resume: drops every record whose "step" is beyond `step` (the step lines after the
  // checkpoint, and round / eval lines written after it), keeps the rest in order, and drops a torn
  // last line; rewritten atomically, then appending continues.
  void truncate_after(int64_t step);

  const std::string& path() const { return path_; }

 private:
  void open();

  std::string path_;
  std::ofstream out_;
};

// All records in file order. A last line without its newline (a write cut by a kill) is skipped;
// any other bad line is an error naming the file and the line.
std::vector<nlohmann::json> read_metrics(const std::string& path);

}  // namespace stal3d::trainers
