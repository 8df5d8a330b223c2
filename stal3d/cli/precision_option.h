#pragma once
// `--precision fp32|bf16`, the same flag on every subcommand that runs the detector.

#include <CLI/App.hpp>

#include <string>
#include <vector>

#include "stal3d/modules/common/precision.h"

namespace stal3d::cli {

// Registers the flag; `value` stays empty when it is not given.
void add_precision_option(CLI::App* sub, std::string* value);

// The flag as an experiment-config override ("precision=bf16"), appended when it was given.
void append_precision_override(const std::string& value, std::vector<std::string>* overrides);

// The flag's precision, fp32 when it was not given.
nn::Precision precision_from_option(const std::string& value);

}  // namespace stal3d::cli
