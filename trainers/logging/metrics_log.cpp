#include "stal3d/trainers/logging/metrics_log.h"

#include <c10/util/Exception.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "stal3d/common/atomic_file.h"

namespace stal3d::trainers {
namespace {

struct Line {
  std::string text;
  bool complete;  // ended by '\n'
};

std::vector<Line> read_lines(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  TORCH_CHECK(in.good(), "cannot open metrics log '", path, "'");
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  std::vector<Line> lines;
  size_t begin = 0;
  while (begin < text.size()) {
    const size_t end = text.find('\n', begin);
    if (end == std::string::npos) {
      lines.push_back({text.substr(begin), false});
      break;
    }
    lines.push_back({text.substr(begin, end - begin), true});
    begin = end + 1;
  }
  return lines;
}

nlohmann::json parse_record(const std::string& text, const std::string& path, size_t line_no) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    TORCH_CHECK(false, path, ":", line_no, ": invalid JSON: ", e.what());
  }
  TORCH_CHECK(j.is_object() && j.contains("kind") && j["kind"].is_string(), path, ":", line_no,
              ": expected an object with a string \"kind\", got ", text.substr(0, 80));
  return j;
}

}  // namespace

MetricsLog::MetricsLog(std::string path) : path_(std::move(path)) {
  // A line torn by a kill would glue onto the next record: drop it before appending.
  std::error_code ec;
  if (std::filesystem::file_size(path_, ec) > 0 && !ec) {
    const std::vector<Line> lines = read_lines(path_);
    if (!lines.empty() && !lines.back().complete) {
      std::string kept;
      for (size_t i = 0; i + 1 < lines.size(); ++i) kept += lines[i].text + '\n';
      write_file_atomic(path_, kept);
    }
  }
  open();
}

void MetricsLog::open() {
  const std::filesystem::path p(path_);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  out_.close();
  out_.clear();
  out_.open(path_, std::ios::app | std::ios::binary);
  TORCH_CHECK(out_.good(), "cannot open metrics log '", path_, "' for appending: ", std::strerror(errno));
}

void MetricsLog::append(const nlohmann::json& record) {
  TORCH_CHECK(record.is_object() && record.contains("kind") && record["kind"].is_string(),
              "MetricsLog::append: a record must be an object with a string \"kind\", got ", record.dump());
  // Non-finite numbers become null (JSON has no NaN); a NaN loss stays visible as a gap in the plot.
  out_ << record.dump() << '\n' << std::flush;
  TORCH_CHECK(out_.good(), "writing to metrics log '", path_, "' failed");
}

void MetricsLog::truncate_after(int64_t step) {
  out_.close();
  std::string kept;
  size_t line_no = 0;
  for (const Line& line : read_lines(path_)) {
    ++line_no;
    if (!line.complete) break;
    if (line.text.empty()) continue;
    const nlohmann::json j = parse_record(line.text, path_, line_no);
    if (j.contains("step") && j["step"].is_number() && j["step"].get<double>() > static_cast<double>(step)) continue;
    kept += line.text;
    kept += '\n';
  }
  write_file_atomic(path_, kept);
  open();
}

std::vector<nlohmann::json> read_metrics(const std::string& path) {
  std::vector<nlohmann::json> out;
  size_t line_no = 0;
  for (const Line& line : read_lines(path)) {
    ++line_no;
    if (!line.complete) break;
    if (line.text.empty()) continue;
    out.push_back(parse_record(line.text, path, line_no));
  }
  return out;
}

}  // namespace stal3d::trainers
