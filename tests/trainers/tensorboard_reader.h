#pragma once
// The tests' view of TensorBoard event files: tests/python/read_tfevents.py, a reader written
// apart from the C++ writer (its own CRC-32C table and protobuf decoding), run on one file.

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace stal3d::test {

inline bool have_python3() { return std::filesystem::exists("/usr/bin/python3"); }

// The event files of `dir`, sorted by name.
inline std::vector<std::string> event_files(const std::string& dir) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    if (e.path().filename().string().rfind("events.out.tfevents.", 0) == 0) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// The reader's JSON for `file`; nullopt (and `*status` set) when it refused the file.
inline std::optional<nlohmann::json> read_tfevents(const std::string& file, int* status = nullptr) {
  const std::string cmd = std::string("/usr/bin/python3 '") + STAL3D_SOURCE_DIR + "/tests/python/read_tfevents.py' '" +
                          file + "' 2>/dev/null";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (pipe == nullptr) return std::nullopt;
  std::string text;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) text.append(buf, n);
  const int rc = ::pclose(pipe);
  if (status) *status = rc;
  if (rc != 0) return std::nullopt;
  return nlohmann::json::parse(text);
}

// The (step, value) pairs of scalar `tag`, in file order.
inline std::vector<std::pair<int64_t, double>> scalar_series(const nlohmann::json& events, const std::string& tag) {
  std::vector<std::pair<int64_t, double>> out;
  for (const nlohmann::json& s : events["scalars"]) {
    if (s["tag"] == tag) out.emplace_back(s["step"].get<int64_t>(), s["value"].get<double>());
  }
  return out;
}

}  // namespace stal3d::test
