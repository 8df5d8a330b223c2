#pragma once
// Reading layered JSON configs: `_base_` inheritance and command-line `--set key.sub=value`
// overrides, applied to the raw JSON before the strict typed parsers see it (so an override with a
// typo is rejected by the parser like a typo in the file).

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace stal3d::config {

// Loads `path`; when it has "_base_" (a path or a list of paths, relative to this file's folder),
// the bases are loaded first (recursively, cycles are errors) and this file is merged over them:
// objects merge key by key, anything else (arrays included) replaces. `"_delete_": true` inside an
// object drops the inherited value of that key before merging.
nlohmann::json load_layered_json(const std::string& path);

// Deep merge of `over` into `base` with the rules above.
void merge_json(nlohmann::json& base, const nlohmann::json& over);

// One override "a.b[2].c=value": the value is parsed as JSON when it is valid JSON (numbers,
// true/false, null, arrays, objects, quoted strings) and taken as a plain string otherwise.
// Missing objects on the way are created; indexing a missing array element is an error.
void apply_override(nlohmann::json& config, const std::string& assignment);
void apply_overrides(nlohmann::json& config, const std::vector<std::string>& assignments);

}  // namespace stal3d::config
