#pragma once
// Foliage as a scattering volume instead of a solid surface. A ray that enters a volume of
// extinction coefficient sigma (1/m) is answered at a free path s ~ Exp(sigma) past its entry, or
// passes through when s is longer than its chord L: so a volume answers 1 - exp(-sigma L) of the
// rays that cross it, and its returns spread through its depth as real hedges and tree crowns do.
// The random numbers are a hash of (scene seed, ray, primitive): the same whatever order the caster
// tests shapes in, and the scene's random stream is left alone.

#include <cstdint>

#include "stal3d/sim/primitives.h"

namespace stal3d::sim {

// A uniform number in [0, 1) from a key, and keys mixed from their parts (SplitMix64).
double hash_uniform(std::uint64_t key);
std::uint64_t hash_key(std::uint64_t seed, std::uint64_t ray, std::uint64_t shape);

// Where the ray o + t d (d unit) is scattered inside the volume p within (t_min, t_max): true with
// `t` and the cosine of the incidence on the leaf it met (leaves face every way: |cos| uniform).
bool scatter_in_volume(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, std::uint64_t key,
                       double& t, float& cos_incidence);

}  // namespace stal3d::sim
