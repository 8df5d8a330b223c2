#pragma once
// TensorBoard curves of a run, mirrored from its metrics.jsonl (logging/metrics_log.h): every record
// the trainer appends is also written as scalar summaries (and an image summary when the record
// names a picture), into `<run>/tensorboard/`. The event files are a function of metrics.jsonl and
// the run folder's pictures: a resume, which truncates the log, rebuilds them, so TensorBoard never
// shows the discarded steps twice.

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "stal3d/trainers/logging/tensorboard_writer.h"

namespace stal3d::trainers {

// The key of a record that names a PNG picture (a path relative to the run folder).
inline constexpr const char* kImageKey = "image";

// The scalars TensorBoard gets from one record: every number or bool at the top level except the
// record's coordinates ("step", "epoch", "round", "wall_time"); a name with a prefix keeps it
// ("loss/cls", "ap/Car_3d_moderate_r40"), any other goes under its record's kind ("step/lr").
// A record without a "step" gives none (TensorBoard needs one).
std::vector<std::pair<std::string, double>> tensorboard_scalars(const nlohmann::json& record);

// Width and height of a PNG from its header; an error naming `what` if the bytes are not a PNG.
std::pair<int, int> png_size(const std::string& png, const std::string& what);

class TensorBoardMirror {
 public:
  // `dir`: the event files' folder; `run_dir`: what a record's picture path is relative to. Starts
  // as rebuild(records) does.
  TensorBoardMirror(std::string dir, std::string run_dir, const std::vector<nlohmann::json>& records = {});

  void add(const nlohmann::json& record);
  // Removes the folder's event files and writes `records` again.
  void rebuild(const std::vector<nlohmann::json>& records);

  const std::string& event_file() const { return writer_->path(); }

 private:
  void add_image(const nlohmann::json& record, int64_t step, double wall_time);

  std::string dir_, run_dir_;
  std::unique_ptr<TensorBoardWriter> writer_;
};

}  // namespace stal3d::trainers
