#pragma once
// The run folder of one experiment (layout in trainer.h) and what is written into it as the run
// goes: the resolved config, log.txt, metrics.jsonl with its TensorBoard mirror, report.json and
// the plots. Only the writing process (rank 0) creates or writes anything; on the other ranks the
// writes are no-ops and the paths still resolve (resume reads the folder on every rank).

#include <nlohmann/json.hpp>

#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "stal3d/trainers/checkpoint/run_lock.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/logging/tensorboard_mirror.h"

namespace stal3d::trainers {

class RunFolder {
 public:
  // The writer takes the folder's lock, creates its sub-folders and refuses a folder that already
  // holds a run unless `resume`; then writes config.json and opens the log and the metrics.
  RunFolder(std::string dir, bool writer, bool resume, const nlohmann::json& resolved_config);

  const std::string& dir() const { return dir_; }
  std::string path(const std::string& relative) const { return dir_ + "/" + relative; }
  bool writer() const { return writer_; }

  // Printed and appended to log.txt (writer only).
  void say(const std::string& line);
  // Stamped with the wall time when it has none; nothing for a null line.
  void append_metrics(const nlohmann::json& line);
  // Resume: drops the records of the steps after `run_step` (they run again), rebuilds the
  // TensorBoard mirror, and returns the evaluation records kept.
  nlohmann::json truncate_metrics_after(int64_t run_step);
  std::vector<nlohmann::json> metrics() const;

  // report.json and the PNG curves of metrics.jsonl.
  void write_report(const nlohmann::json& report);
  // The folder is held while a run runs, not while a finished Trainer lives on.
  void release_lock() { lock_.reset(); }

 private:
  std::string dir_;
  bool writer_;
  std::unique_ptr<RunLock> lock_;
  std::ofstream log_;
  bool log_lost_ = false;  // a write to log.txt failed (warned once)
  std::unique_ptr<MetricsLog> metrics_;
  std::unique_ptr<TensorBoardMirror> tensorboard_;
};

}  // namespace stal3d::trainers
