#include "stal3d/eval/eval_table.h"

#include <cstdio>
#include <sstream>

#include "stal3d/common/atomic_file.h"
#include "stal3d/eval/difficulty.h"

namespace stal3d::eval {
namespace {

std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

const char* const kSetNames[kNumOverlapSets] = {"strict", "loose"};
const char* const kRowLabels[kNumMetrics] = {"bbox AP:", "bev  AP:", "3d   AP:", "aos  AP:"};

void append_block(std::ostringstream& out, const std::string& title,
                  const std::array<std::array<double, 3>, kNumMetrics>& ap, bool has_aos) {
  out << title << "\n";
  for (int m = 0; m < kNumMetrics; ++m) {
    if (m == kMetricAos && !has_aos) continue;
    // OpenPCDet prints AOS with 2 decimals and the others with 4.
    const int digits = m == kMetricAos ? 2 : 4;
    out << kRowLabels[m] << fixed(ap[m][0], digits) << ", " << fixed(ap[m][1], digits) << ", "
        << fixed(ap[m][2], digits) << "\n";
  }
}

std::string overlap_title(const std::array<double, 3>& o) {
  return fixed(o[0], 2) + ", " + fixed(o[1], 2) + ", " + fixed(o[2], 2) + ":";
}

nlohmann::json by_difficulty(const std::array<double, 3>& v) {
  nlohmann::json j;
  for (int d = 0; d < kNumDifficulties; ++d) j[difficulty_name(d)] = v[d];
  return j;
}

}  // namespace

std::string format_eval_table(const EvalResult& r) {
  std::ostringstream out;
  for (const auto& c : r.results) {
    append_block(out, c.cls + " AP@" + overlap_title(c.min_overlap), c.ap_r11, r.has_aos);
    append_block(out, c.cls + " AP_R40@" + overlap_title(c.min_overlap), c.ap_r40, r.has_aos);
  }
  std::string names;
  for (const auto& c : r.classes) names += (names.empty() ? "" : ", ") + c;
  for (int s = 0; s < kNumOverlapSets; ++s) {
    append_block(out, std::string("Mean (") + names + ") AP@" + kSetNames[s] + ":", r.mean_r11[s],
                 r.has_aos);
    append_block(out, std::string("Mean (") + names + ") AP_R40@" + kSetNames[s] + ":",
                 r.mean_r40[s], r.has_aos);
  }
  return out.str();
}

nlohmann::json eval_result_to_json(const EvalResult& r) {
  nlohmann::json j;
  j["num_frames"] = r.num_frames;
  j["classes"] = r.classes;
  j["protocol"] = "KITTI official (41 recall samples; R40 skips recall 0; strict > overlap)";
  nlohmann::json results = nlohmann::json::object(), flat = nlohmann::json::object();
  for (const auto& c : r.results) {
    nlohmann::json e;
    e["min_overlaps"] = {
        {"bbox", c.min_overlap[0]}, {"bev", c.min_overlap[1]}, {"3d", c.min_overlap[2]}};
    e["num_gt"] = {{"easy", c.num_gt[0]}, {"moderate", c.num_gt[1]}, {"hard", c.num_gt[2]}};
    for (int m = 0; m < kNumMetrics; ++m) {
      if (m == kMetricAos && !r.has_aos) continue;
      const char* mn = metric_name(m);
      e["AP_R11"][mn] = by_difficulty(c.ap_r11[m]);
      e["AP_R40"][mn] = by_difficulty(c.ap_r40[m]);
      for (int d = 0; d < kNumDifficulties; ++d) {
        const PrCurve& curve = c.curves[m][d];
        e["precision"][mn][difficulty_name(d)] = curve.precision;
        e["thresholds"][mn][difficulty_name(d)] = curve.thresholds;
        const std::string key = c.cls + "_" + mn + "/" + difficulty_name(d);
        const std::string suffix = c.overlap_set == kStrict ? "" : "_loose";
        flat[key + "_R11" + suffix] = c.ap_r11[m][d];
        flat[key + "_R40" + suffix] = c.ap_r40[m][d];
      }
    }
    results[c.cls][kSetNames[c.overlap_set]] = e;
  }
  j["results"] = results;
  nlohmann::json mean;
  for (int s = 0; s < kNumOverlapSets; ++s) {
    for (int m = 0; m < kNumMetrics; ++m) {
      if (m == kMetricAos && !r.has_aos) continue;
      mean[kSetNames[s]]["AP_R11"][metric_name(m)] = by_difficulty(r.mean_r11[s][m]);
      mean[kSetNames[s]]["AP_R40"][metric_name(m)] = by_difficulty(r.mean_r40[s][m]);
    }
  }
  j["mean"] = mean;
  j["flat"] = flat;
  return j;
}

void write_eval_json(const std::string& path, const EvalResult& result) {
  write_file_atomic(path, eval_result_to_json(result).dump(2) + "\n");
}

}  // namespace stal3d::eval
