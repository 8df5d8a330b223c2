#pragma once
// Layered JSON files: `_base_` inheritance, shared by the experiment configs and the simulator's
// domain presets.

#include <nlohmann/json.hpp>

#include <string>

namespace stal3d::io {

// Loads `path`; when it has "_base_" (a path or a list of paths, relative to this file's folder),
// the bases are loaded first (recursively, cycles are errors) and this file is merged over them:
// objects merge key by key, anything else (arrays included) replaces. `"_delete_": true` inside an
// object drops the inherited value of that key before merging.
nlohmann::json load_layered_json(const std::string& path);

// Deep merge of `over` into `base` with the rules above.
void merge_json(nlohmann::json& base, const nlohmann::json& over);

}  // namespace stal3d::io
