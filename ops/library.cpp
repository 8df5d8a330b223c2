// The one TORCH_LIBRARY block of the `stal3d` namespace; every op file adds its schema with
// TORCH_LIBRARY_FRAGMENT, and kernels register per dispatch key in ops/cpu/.
#include <torch/library.h>

#include <string>

#include "stal3d/version.h"

TORCH_LIBRARY(stal3d, m) {
  m.def("version() -> str", []() { return std::string(STAL3D_VERSION_STRING); });
}
