// The sensor model on a flat, empty scene: ground returns at h / tan(-elevation), the configured
// beam table and azimuth grid.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "sim_support.h"
#include "stal3d/sim/ray_caster.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/sensor_model.h"

namespace stal3d::test {

constexpr double kPi = 3.14159265358979323846;

TEST(SimSensor, FlatGroundRangePerBeam) {
  sim::DomainConfig c = preset("kitti_like");
  c.sensor.dropout = 0;
  const sim::Scene scene = sim::empty_scene(c, true);
  const sim::CastResult cast = sim::cast_rays(scene, c.sensor);
  std::mt19937_64 rng(1);
  const sim::PointCloud pc = sim::returns_from_hits(cast, scene.sensor, c.sensor, c.rain, c.fog, {}, rng);
  ASSERT_GT(pc.size(), 50000u);
  const double h = c.sensor.mount_height, sigma = c.sensor.range_noise;
  std::set<int> beams_seen;
  for (size_t i = 0; i < pc.size(); ++i) {
    ASSERT_EQ(pc.owner[i], sim::kHitGround);
    const double x = pc.xyzi[4 * i], y = pc.xyzi[4 * i + 1], z = pc.xyzi[4 * i + 2] - scene.sensor.z;
    const double hd = std::hypot(x, y), r = std::sqrt(hd * hd + z * z);
    const double e = std::atan2(z, hd);
    // Noise is along the ray, so the elevation identifies the beam.
    int beam = 0;
    for (int b = 1; b < cast.beams; ++b)
      if (std::abs(cast.elevation_rad[b] - e) < std::abs(cast.elevation_rad[beam] - e)) beam = b;
    ASSERT_LT(std::abs(cast.elevation_rad[beam] - e), 1e-4);
    const double eb = cast.elevation_rad[beam];
    ASSERT_LT(eb, 0);
    const double expected_hd = h / std::tan(-eb), expected_r = expected_hd / std::cos(eb);
    ASSERT_NEAR(r, expected_r, 5 * sigma + 1e-3) << "beam " << beam;
    beams_seen.insert(beam);
  }
  // Every beam whose ground return is in range and clearly above the detection threshold
  // (power = rho sin(-e) / r^2 with r = h / sin(-e)) returns something.
  int reachable = 0;
  for (int b = 0; b < cast.beams; ++b) {
    const double s = std::sin(-cast.elevation_rad[b]);
    if (s <= 0) continue;
    const double power = sim::kGroundReflectivity * s * s * s / (h * h);
    if (h / s < c.sensor.max_range * 0.9 && power > 2 * c.sensor.min_power) ++reachable;
  }
  EXPECT_GT(reachable, 40);
  EXPECT_GE(static_cast<int>(beams_seen.size()), reachable);
}

TEST(SimSensor, BeamTableAndAzimuthGrid) {
  sim::DomainConfig c = preset("nuscenes_like");
  c.sensor.dropout = 0;
  c.sensor.range_noise = 0;
  const sim::Scene scene = sim::empty_scene(c, true);
  const sim::CastResult cast = sim::cast_rays(scene, c.sensor);
  EXPECT_EQ(cast.beams, 32);
  EXPECT_EQ(cast.azimuth_steps, 1084);
  EXPECT_EQ(cast.hits.size(), 32u * 1084u);
  EXPECT_NEAR(cast.elevation_rad.front() * 180 / kPi, 10.0, 1e-5);
  EXPECT_NEAR(cast.elevation_rad.back() * 180 / kPi, -30.0, 1e-5);
  std::mt19937_64 rng(2);
  const sim::PointCloud pc = sim::returns_from_hits(cast, scene.sensor, c.sensor, c.rain, c.fog, {}, rng);
  // The lowest beam hits the ground at every firing: one point per azimuth step, on the grid.
  std::set<long> steps;
  const double lowest = cast.elevation_rad.back();
  for (size_t i = 0; i < pc.size(); ++i) {
    const double x = pc.xyzi[4 * i], y = pc.xyzi[4 * i + 1], z = pc.xyzi[4 * i + 2] - scene.sensor.z;
    if (std::abs(std::atan2(z, std::hypot(x, y)) - lowest) > 1e-4) continue;
    const double k = (std::atan2(y, x) + kPi) / (2 * kPi) * cast.azimuth_steps - 0.5;
    ASSERT_NEAR(k, std::round(k), 1e-3);
    steps.insert(std::lround(k));
  }
  EXPECT_EQ(steps.size(), 1084u);
}

}  // namespace stal3d::test
