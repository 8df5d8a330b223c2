#include "stal3d/trainers/run/run_folder.h"

#include <c10/util/Exception.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>

#include "stal3d/common/atomic_file.h"
#include "stal3d/trainers/logging/metrics_plots.h"

namespace stal3d::trainers {
namespace fs = std::filesystem;

RunFolder::RunFolder(std::string dir, bool writer, bool resume, const nlohmann::json& resolved_config)
    : dir_(std::move(dir)), writer_(writer) {
  if (!writer_) return;
  lock_ = std::make_unique<RunLock>(dir_);
  for (const char* sub : {"ckpt", "ps_label", "eval", "plots"}) fs::create_directories(path(sub));
  TORCH_CHECK(resume || !fs::exists(path("ckpt/latest.txt")), dir_,
              " already holds a run (ckpt/latest.txt); pass --resume to continue it, or choose another --output "
              "or tag (nothing was overwritten)");
  write_file_atomic(path("config.json"), resolved_config.dump(2) + "\n");
  log_.open(path("log.txt"), std::ios::app);
  metrics_ = std::make_unique<MetricsLog>(path("metrics.jsonl"));
  tensorboard_ = std::make_unique<TensorBoardMirror>(path("tensorboard"), dir_, read_metrics(path("metrics.jsonl")));
}

void RunFolder::say(const std::string& line) {
  if (!writer_) return;
  std::cout << line << std::endl;
  if (!log_.is_open() || log_lost_) return;
  log_ << line << std::endl;
  if (log_) return;
  // The log is a copy of what was printed: a failed write (a full disk) must not stop the run,
  // which stops on its own when a checkpoint or metrics write fails, but it must not pass unseen.
  log_lost_ = true;
  std::cerr << "warning: writing to " << path("log.txt") << " failed (" << std::strerror(errno)
            << "); from here on the log has only what is printed" << std::endl;
}

void RunFolder::append_metrics(const nlohmann::json& line) {
  if (!metrics_ || line.is_null()) return;
  nlohmann::json stamped = line;
  if (!stamped.contains("wall_time")) stamped["wall_time"] = wall_time_now();
  metrics_->append(stamped);
  tensorboard_->add(stamped);
}

nlohmann::json RunFolder::truncate_metrics_after(int64_t run_step) {
  nlohmann::json evals = nlohmann::json::array();
  if (!writer_) return evals;
  metrics_->truncate_after(run_step);
  const std::vector<nlohmann::json> kept = metrics();
  tensorboard_->rebuild(kept);
  for (const nlohmann::json& line : kept) {
    if (line.value("kind", "") == "eval") evals.push_back(line);
  }
  return evals;
}

std::vector<nlohmann::json> RunFolder::metrics() const {
  if (!writer_) return {};
  return read_metrics(path("metrics.jsonl"));
}

void RunFolder::write_report(const nlohmann::json& report) {
  if (!writer_) return;
  write_file_atomic(path("report.json"), report.dump(2) + "\n");
  try {
    plot_metrics(path("metrics.jsonl"), path("plots"));
  } catch (const std::exception& e) {
    say(std::string("plots skipped: ") + e.what());
  }
}

}  // namespace stal3d::trainers
