#include "stal3d/trainers/distributed/dist_options.h"

#include <c10/util/Exception.h>

#include <cstdlib>
#include <stdexcept>

namespace stal3d::trainers::dist {
namespace {

const char* env(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? v : nullptr;
}

int64_t env_int(const char* name, int64_t fallback) {
  const char* v = env(name);
  if (v == nullptr) return fallback;
  char* end = nullptr;
  const long long x = std::strtoll(v, &end, 10);
  TORCH_CHECK(end != v && *end == '\0', "environment variable ", name, "='", v, "': expected an integer");
  return x;
}

}  // namespace

DistOptions dist_options_from_env(DistOptions o) {
  o.rank = static_cast<int>(env_int("RANK", o.rank));
  o.world_size = static_cast<int>(env_int("WORLD_SIZE", o.world_size));
  if (const char* a = env("MASTER_ADDR")) o.master_addr = a;
  o.master_port = static_cast<int>(env_int("MASTER_PORT", o.master_port));
  if (const char* i = env("GLOO_SOCKET_IFNAME")) o.interface = i;
  if (const char* t = env("STAL3D_DIST_TOKEN")) o.token = t;
  if (const char* f = env("STAL3D_DIST_STORE_FILE")) o.store_file = f;
  if (const char* t = env("STAL3D_DIST_TIMEOUT")) {
    char* end = nullptr;
    o.timeout_s = std::strtod(t, &end);
    TORCH_CHECK(end != t && *end == '\0', "environment variable STAL3D_DIST_TIMEOUT='", t, "': expected seconds");
  }
  return o;
}

void validate(const DistOptions& o) {
  TORCH_CHECK(o.world_size >= 1, "distributed: world size must be >= 1, got ", o.world_size);
  TORCH_CHECK(o.rank >= 0 && o.rank < o.world_size, "distributed: rank must be in [0, ", o.world_size, "), got ",
              o.rank);
  TORCH_CHECK(o.master_port >= 1 && o.master_port <= 65535, "distributed: master port must be in 1..65535, got ",
              o.master_port);
  TORCH_CHECK(!o.master_addr.empty(), "distributed: the master address is empty");
  TORCH_CHECK(o.timeout_s > 0, "distributed: timeout must be > 0 seconds, got ", o.timeout_s);
  TORCH_CHECK(o.bucket_bytes > 0, "distributed: bucket size must be > 0 bytes, got ", o.bucket_bytes);
  TORCH_CHECK(!o.distributed() || !o.store_file.empty() || !o.token.empty(),
              "distributed: a multi-machine job needs a secret that every rank holds: pass the same --dist-token "
              "(or STAL3D_DIST_TOKEN) to every rank, e.g. one from `head -c 32 /dev/urandom | base64`; the store "
              "admits only processes that prove it");
}

}  // namespace stal3d::trainers::dist
