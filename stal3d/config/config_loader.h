#pragma once
// Reading layered JSON configs: `_base_` inheritance and command-line `--set key.sub=value`
// overrides, applied to the raw JSON before the strict typed parsers see it (so an override with a
// typo is rejected by the parser like a typo in the file).

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "stal3d/io/layered_json.h"

namespace stal3d::config {

using io::load_layered_json;
using io::merge_json;

// One override "a.b[2].c=value": the value is parsed as JSON when it is valid JSON (numbers,
// true/false, null, arrays, objects, quoted strings) and taken as a plain string otherwise.
// Missing objects on the way are created; indexing a missing array element is an error.
void apply_override(nlohmann::json& config, const std::string& assignment);
void apply_overrides(nlohmann::json& config, const std::vector<std::string>& assignments);

}  // namespace stal3d::config
