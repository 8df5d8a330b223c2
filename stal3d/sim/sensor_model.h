#pragma once
// Ray hits -> the points a LiDAR reports: detection threshold on the received power, per-firing
// dropout, Gaussian range noise, an intensity from reflectivity and incidence, and rain (see
// weather.h). Every firing consumes the same random draws whatever happens to it, so two rain
// rates on the same scene differ only where the rain changes the outcome (monotone effects).

#include <cstdint>
#include <random>
#include <vector>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/ray_caster.h"

namespace stal3d::sim {

enum : std::int32_t { kHitDroplet = -4 };

struct PointCloud {
  std::vector<float> xyzi;           // N x 4: x, y, z, intensity in [0, 1]
  std::vector<std::int32_t> owner;   // N: object index or kHitGround / kHitStatic / kHitDroplet
  std::size_t size() const { return owner.size(); }
};

PointCloud returns_from_hits(const CastResult& cast, Vec3 sensor_origin, const SensorOptions& sensor,
                             const RainOptions& rain, const FogOptions& fog, const Weather& weather,
                             std::mt19937_64& rng);

}  // namespace stal3d::sim
