#include "stal3d/common/runtime.h"

#include <ATen/Parallel.h>
#include <c10/util/Exception.h>
#include <malloc.h>
#include <omp.h>
#include <unistd.h>

#include <cstdlib>
#include <limits>
#include <sstream>
#include <string>

namespace stal3d {
namespace {

bool g_allocator_tuned = false;

int online_cores() {
  const long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n > 0 ? static_cast<int>(n) : 1;
}

int parse_int_env(const char* name, int fallback) {
  const char* value = std::getenv(name);
  if (value == nullptr || *value == '\0') return fallback;
  char* end = nullptr;
  const long parsed = std::strtol(value, &end, 10);
  TORCH_CHECK(end != value && *end == '\0' && parsed >= 0 && parsed <= 4096, "environment variable ",
              name, " must be a non-negative integer, got '", value, "'");
  return static_cast<int>(parsed);
}

}  // namespace

void init_runtime(const RuntimeOptions& options) {
  TORCH_CHECK(options.num_threads >= 0, "RuntimeOptions.num_threads must be >= 0, got ",
              options.num_threads);
  if (options.tune_allocator) {
    mallopt(M_MMAP_MAX, 0);
    const std::size_t cap = static_cast<std::size_t>(std::numeric_limits<int>::max());
    mallopt(M_TRIM_THRESHOLD, static_cast<int>(std::min(options.trim_threshold_bytes, cap)));
    mallopt(M_TOP_PAD, 64 << 20);
    g_allocator_tuned = true;
  }
  const int threads = options.num_threads > 0 ? options.num_threads : online_cores();
  at::set_num_threads(threads);
  omp_set_num_threads(threads);
}

RuntimeOptions runtime_options_from_env(RuntimeOptions defaults) {
  defaults.num_threads = parse_int_env("STAL3D_NUM_THREADS", defaults.num_threads);
  defaults.tune_allocator = parse_int_env("STAL3D_TUNE_MALLOC", defaults.tune_allocator ? 1 : 0) != 0;
  return defaults;
}

std::string describe_runtime() {
  std::ostringstream s;
  s << "threads=" << at::get_num_threads() << " allocator=" << (g_allocator_tuned ? "tuned" : "default");
  return s.str();
}

}  // namespace stal3d
