#pragma once
// Casts every firing of a spinning multi-beam LiDAR into a Scene: beam-major order (beam 0 =
// highest elevation), azimuth step a at angle -pi + 2 pi (a + 0.5) / steps (plus its jitter). A
// moving sensor casts each firing from where it is at that firing's time. Primitives are binned
// by the azimuth interval they cover and culled by their elevation interval, so a ray tests only
// the few shapes in its direction: no BVH needed at ~150k rays per frame.

#include <cstdint>
#include <vector>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/scene.h"

namespace stal3d::sim {

// What the first surface along a ray is.
enum : std::int32_t { kHitNone = -3, kHitGround = -2, kHitStatic = -1 };

constexpr float kGroundReflectivity = 0.15f;  // asphalt at 905 nm

struct RayHit {
  float range = 0;        // metres along the ray; 0 when nothing was hit
  float reflectivity = 0;
  float cos_incidence = 0;
  std::int32_t owner = kHitNone;  // object index (>= 0) or one of kHit*
};

// What moves within one sweep (SensorOptions::ego_speed, azimuth_jitter_deg), drawn per frame.
struct SweepMotion {
  double ego_speed = 0;             // m/s along the ego's heading (+x at the forward-facing moment)
  std::uint64_t jitter_seed = 0;    // the firings' azimuth errors (a hash per ray)
  double yaw_rate = 0;              // rad/s, counter-clockwise: the ego turns along an arc
};

struct CastResult {
  int beams = 0, azimuth_steps = 0;
  std::vector<float> elevation_rad;  // per beam
  std::vector<float> azimuth_rad;    // per ray, only when the azimuths jitter (else the grid's)
  std::vector<RayHit> hits;          // beams * azimuth_steps, beam-major
  // Per object: rays that cross any of its parts within max range, and rays whose first hit it is.
  std::vector<int> expected_rays, visible_rays;
  // The direction a ray was cast in. Its point is reported at the beam's laser origin (the sensor
  // raised by SensorOptions::origin_height) + range * direction, also when the sensor had moved at
  // that firing (an uncompensated sweep).
  Vec3 direction(int beam, int step) const;
};

// Time of the firing at azimuth `az` (radians) within a clockwise sweep of `period` s, relative to
// the forward-facing moment (az = 0): +period/2 at az -> -pi, -period/2 at az -> +pi.
double firing_time(double az, double period);

CastResult cast_rays(const Scene& scene, const SensorOptions& sensor, const SweepMotion& motion = {});

}  // namespace stal3d::sim
