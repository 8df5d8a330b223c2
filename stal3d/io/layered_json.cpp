#include "stal3d/io/layered_json.h"

#include <c10/util/Exception.h>

#include <filesystem>
#include <set>

#include "stal3d/io/json_reader.h"

namespace stal3d::io {
namespace fs = std::filesystem;
namespace {

nlohmann::json load_recursive(const fs::path& path, std::set<std::string>& active) {
  const std::string key = fs::weakly_canonical(path).string();
  TORCH_CHECK(active.insert(key).second, path.string(), ": _base_ inheritance cycle");
  nlohmann::json own = load_json_file(path.string());
  TORCH_CHECK(own.is_object(), path.string(), ": expected a JSON object at the top level, got ", own.type_name());
  nlohmann::json result = nlohmann::json::object();
  if (own.contains("_base_")) {
    nlohmann::json bases = own["_base_"];
    if (bases.is_string()) bases = nlohmann::json::array({bases});
    TORCH_CHECK(bases.is_array(), path.string(), ": _base_: expected a path or a list of paths, got ", bases.dump());
    for (const auto& b : bases) {
      TORCH_CHECK(b.is_string(), path.string(), ": _base_: expected a path, got ", b.dump());
      const fs::path base_path = path.parent_path() / b.get<std::string>();
      TORCH_CHECK(fs::exists(base_path), path.string(), ": _base_ file ", base_path.string(), " does not exist");
      merge_json(result, load_recursive(base_path, active));
    }
    own.erase("_base_");
  }
  merge_json(result, own);
  active.erase(key);
  return result;
}

}  // namespace

void merge_json(nlohmann::json& base, const nlohmann::json& over) {
  if (!base.is_object() || !over.is_object()) {
    base = over;
    return;
  }
  for (auto it = over.begin(); it != over.end(); ++it) {
    if (it.value().is_object() && it.value().value("_delete_", false)) {
      nlohmann::json fresh = it.value();
      fresh.erase("_delete_");
      base[it.key()] = fresh;
    } else if (base.contains(it.key())) {
      merge_json(base[it.key()], it.value());
    } else {
      base[it.key()] = it.value();
    }
  }
}

nlohmann::json load_layered_json(const std::string& path) {
  TORCH_CHECK(fs::exists(path), path, ": config file does not exist");
  std::set<std::string> active;
  return load_recursive(path, active);
}

}  // namespace stal3d::io
