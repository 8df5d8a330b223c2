#pragma once
// Strict reading of JSON configs: every value is read through a JsonObject that knows its path
// ("second_iou_lite.json: dense_head.classes[0].sizes"), type errors name that path and what was
// expected, and finish() rejects keys nobody read (a typo is an error, not a silent default).
// Keys starting with '_' are comments and are never rejected.

#include <nlohmann/json.hpp>

#include <set>
#include <string>
#include <vector>

namespace stal3d::io {

class JsonObject {
 public:
  JsonObject(const nlohmann::json& value, std::string path);

  bool has(const std::string& key) const;

  // Required / optional values; T is bool, int64_t, double, std::string or a std::vector of those
  // (or of vectors of them).
  template <typename T>
  T require(const std::string& key);
  template <typename T>
  T get(const std::string& key, const T& fallback);

  // Optional numbers restricted to [lo, hi]; the error names the key and the range.
  double number_in(const std::string& key, double fallback, double lo, double hi);
  int64_t integer_in(const std::string& key, int64_t fallback, int64_t lo, int64_t hi);

  JsonObject object(const std::string& key);
  std::vector<JsonObject> objects(const std::string& key);
  // The keys present, comments ('_') left out: for objects keyed by name ({"Car": ...}).
  std::vector<std::string> keys() const;

  // Throws for keys that were never read, listing the known ones.
  void finish() const;

  const std::string& path() const { return path_; }
  // The path of a key of this object, as errors name it.
  std::string where(const std::string& key) const;

 private:
  const nlohmann::json& at(const std::string& key);

  const nlohmann::json& value_;
  std::string path_;
  std::set<std::string> read_;
};

// Parses a file; errors name the file and, for syntax errors, the byte offset.
nlohmann::json load_json_file(const std::string& path);

}  // namespace stal3d::io
