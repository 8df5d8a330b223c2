#pragma once
// The curves of a run's metrics.jsonl (metrics_log.h) as PNGs in `out_dir`: loss.png ("loss/"
// terms of step records vs step), ap.png ("ap/" values of eval records vs round, or epoch),
// pseudo_labels.png and pseudo_label_quality.png (round records), size_error.png and
// centre_error.png (eval records)
// and diagnostics.png ("diag/" values of epoch records). A plot without data is skipped. Returns
// the files written.

#include <string>
#include <vector>

namespace stal3d::trainers {

std::vector<std::string> plot_metrics(const std::string& metrics_path, const std::string& out_dir);

}  // namespace stal3d::trainers
