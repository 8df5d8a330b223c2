#include "stal3d/config/config_loader.h"

#include <c10/util/Exception.h>


namespace stal3d::config {
namespace {

// Splits "a.b[2].c" into keys and indices; an index is stored as a number.
std::vector<nlohmann::json> split_path(const std::string& path, const std::string& assignment) {
  std::vector<nlohmann::json> parts;
  std::string current;
  auto flush = [&] {
    if (!current.empty()) parts.emplace_back(current);
    current.clear();
  };
  for (size_t i = 0; i < path.size(); ++i) {
    const char c = path[i];
    if (c == '.') {
      TORCH_CHECK(!current.empty() || (!parts.empty() && parts.back().is_number()),
                  "--set ", assignment, ": empty key in '", path, "'");
      flush();
    } else if (c == '[') {
      flush();
      const size_t close = path.find(']', i);
      TORCH_CHECK(close != std::string::npos, "--set ", assignment, ": missing ']' in '", path, "'");
      const std::string index = path.substr(i + 1, close - i - 1);
      TORCH_CHECK(!index.empty() && index.find_first_not_of("0123456789") == std::string::npos, "--set ",
                  assignment, ": expected an array index, got '", index, "'");
      parts.emplace_back(std::stoll(index));
      i = close;
    } else {
      current += c;
    }
  }
  flush();
  TORCH_CHECK(!parts.empty(), "--set ", assignment, ": empty key");
  return parts;
}

}  // namespace

void apply_override(nlohmann::json& config, const std::string& assignment) {
  const size_t eq = assignment.find('=');
  TORCH_CHECK(eq != std::string::npos && eq > 0, "--set ", assignment, ": expected key.sub=value");
  const std::string path = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  nlohmann::json value = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (value.is_discarded()) value = text;
  nlohmann::json* node = &config;
  const std::vector<nlohmann::json> parts = split_path(path, assignment);
  for (const nlohmann::json& part : parts) {
    if (part.is_number()) {
      const auto index = part.get<size_t>();
      TORCH_CHECK(node->is_array() && index < node->size(), "--set ", assignment, ": no element ", index,
                  " to set (the value there is ", node->dump(), ")");
      node = &(*node)[index];
    } else {
      if (node->is_null()) *node = nlohmann::json::object();
      TORCH_CHECK(node->is_object(), "--set ", assignment, ": '", part.get<std::string>(),
                  "' is looked up in a value that is not an object: ", node->dump());
      node = &(*node)[part.get<std::string>()];
    }
  }
  *node = value;
}

void apply_overrides(nlohmann::json& config, const std::vector<std::string>& assignments) {
  for (const std::string& a : assignments) apply_override(config, a);
}

}  // namespace stal3d::config
