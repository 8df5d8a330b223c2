#include "stal3d/sim/volume_scatter.h"

#include <algorithm>
#include <cmath>

namespace stal3d::sim {

double hash_uniform(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

std::uint64_t hash_key(std::uint64_t seed, std::uint64_t ray, std::uint64_t shape) {
  std::uint64_t k = seed * 0xd1b54a32d192ed03ULL;
  k ^= ray + 0x9e3779b97f4a7c15ULL + (k << 6) + (k >> 2);
  k ^= shape * 0xaef17502108ef2d9ULL + (k << 6) + (k >> 2);
  return k;
}

bool scatter_in_volume(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, std::uint64_t key,
                       double& t, float& cos_incidence) {
  double t_in = 0, t_out = 0;
  if (p.density <= 0 || !span(p, o, d, t_in, t_out)) return false;
  t_in = std::max(t_in, t_min);
  t_out = std::min(t_out, t_max);
  if (t_in >= t_out) return false;
  const double free_path = -std::log1p(-hash_uniform(key)) / p.density;
  if (t_in + free_path >= t_out) return false;
  t = t_in + free_path;
  cos_incidence = static_cast<float>(std::max(0.02, hash_uniform(key ^ 0x5851f42d4c957f2dULL)));
  return true;
}

}  // namespace stal3d::sim
