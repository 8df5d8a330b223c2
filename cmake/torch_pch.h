// Precompiled header for stal3d targets that use LibTorch. Only narrow headers: the full
// <torch/torch.h> doubles the PCH size and every TU pays to load it.
#pragma once
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/util/Exception.h>
#include <torch/library.h>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <tuple>
#include <vector>
