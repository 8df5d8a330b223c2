// Rain: fewer points and more near-range clutter the harder it rains, on the same scene.
#include <gtest/gtest.h>

#include <cmath>

#include "sim_support.h"
#include "stal3d/sim/simulator.h"
#include "stal3d/sim/weather.h"

namespace stal3d::test {

TEST(SimWeather, MonotoneInRainRate) {
  const sim::DomainConfig c = preset("kitti_like");
  long prev_points = -1, prev_near = -1;
  for (const double rate : {0.0, 5.0, 20.0, 50.0, 100.0}) {
    const sim::SimFrame f = sim::simulate_frame(c, 7, 0, rate);
    long near = 0;
    for (size_t i = 0; i < f.points.size(); ++i) {
      if (f.points.owner[i] >= 0) continue;
      const double dx = f.points.xyzi[4 * i] - f.scene.sensor.x, dy = f.points.xyzi[4 * i + 1] - f.scene.sensor.y,
                   dz = f.points.xyzi[4 * i + 2] - f.scene.sensor.z;
      if (std::sqrt(dx * dx + dy * dy + dz * dz) < 10) ++near;
    }
    const long points = static_cast<long>(f.points.size());
    if (prev_points >= 0) {
      EXPECT_LT(points, prev_points) << "rain " << rate;
      EXPECT_GT(near, prev_near) << "rain " << rate;
    }
    prev_points = points, prev_near = near;
  }
}

TEST(SimWeather, FogLowersPointsAndAddsNearClutter) {
  const sim::DomainConfig c = preset("kitti_like");
  auto count = [&](double visibility, long* near) {
    const sim::SimFrame f = sim::simulate_frame(c, 7, 0, 0, visibility);
    *near = 0;
    for (size_t i = 0; i < f.points.size(); ++i)
      if (f.points.owner[i] == sim::kHitDroplet) ++*near;
    return static_cast<long>(f.points.size());
  };
  long near_clear = 0, near_light = 0, near_dense = 0;
  const long clear = count(0, &near_clear), light = count(500, &near_light), dense = count(50, &near_dense);
  EXPECT_LT(light, clear);
  EXPECT_LT(dense, light);
  EXPECT_EQ(near_clear, 0);
  EXPECT_GT(near_dense, near_light);
  EXPECT_GT(near_light, 0);
}

TEST(SimWeather, Formulas) {
  const sim::RainOptions o;
  EXPECT_EQ(sim::rain_extinction(o, 0), 0);
  EXPECT_NEAR(sim::rain_extinction(o, 10), o.extinction_a * std::pow(10, o.extinction_b), 1e-12);
  EXPECT_LE(sim::droplet_probability(o, 100), 0.5);
  for (const double u : {0.0, 0.3, 0.999}) {
    const double r = sim::droplet_range(o, u);
    EXPECT_GE(r, 0);
    EXPECT_LE(r, o.scatter_max_range + 1e-9);
  }
  EXPECT_GT(sim::rain_range_sigma(o, 0.02, 50, 100), sim::rain_range_sigma(o, 0.02, 50, 10));
  EXPECT_EQ(sim::rain_range_sigma(o, 0.02, 50, 0), 0.02);
}

}  // namespace stal3d::test
