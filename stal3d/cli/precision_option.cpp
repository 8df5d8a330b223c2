#include "stal3d/cli/precision_option.h"

#include <CLI/Validators.hpp>

namespace stal3d::cli {

void add_precision_option(CLI::App* sub, std::string* value) {
  sub->add_option("--precision", *value,
                  "arithmetic of the sparse and BEV backbones: fp32 (default) or bf16 (needs AVX512-BF16); "
                  "checkpoints run in either")
      ->check(CLI::IsMember({"fp32", "bf16"}));
}

void append_precision_override(const std::string& value, std::vector<std::string>* overrides) {
  if (!value.empty()) overrides->push_back("precision=" + value);
}

nn::Precision precision_from_option(const std::string& value) {
  return value.empty() ? nn::Precision::kFloat32 : nn::parse_precision(value, "--precision");
}

}  // namespace stal3d::cli
