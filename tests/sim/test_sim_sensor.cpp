// The sensor model on a flat, empty scene: ground returns at h / tan(-elevation), the configured
// beam table and azimuth grid.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "sim_support.h"
#include "stal3d/sim/beam_stats.h"
#include "stal3d/sim/ray_caster.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/sensor_model.h"
#include "stal3d/sim/simulator.h"
#include "support.h"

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

// Lasers above the sensor's origin (SensorOptions::beam_origin_height): every return lies on its
// beam's cone from that laser's own origin, the flat ground is met where the raised laser meets it,
// and the per-beam cone fit of `dataset-stats` finds the heights the simulator was given.
TEST(SimSensor, EachLaserCastsFromItsOwnOrigin) {
  sim::DomainConfig c = preset("kitti_like");
  c.sensor.dropout = 0;
  c.sensor.beam_origin_height.points = {{0, 0.21}, {31, 0.198}, {32, 0.126}, {63, 0.116}};
  const std::vector<double> elev = c.sensor.elevations_deg();
  std::vector<double> height;
  for (size_t b = 0; b < elev.size(); ++b) height.push_back(c.sensor.origin_height(static_cast<int>(b)));
  const double sensor_z = c.sensor.ground_z + c.sensor.mount_height;

  // Flat, empty ground: beam b at horizontal range (mount + h_b) / tan(-e_b).
  const sim::Scene flat = sim::empty_scene(c, true);
  const sim::CastResult cast = sim::cast_rays(flat, c.sensor);
  std::mt19937_64 rng(1);
  const sim::PointCloud ground = sim::returns_from_hits(cast, flat.sensor, c.sensor, c.rain, c.fog, {}, rng);
  ASSERT_GT(ground.size(), 50000u);
  std::vector<double> xyz;
  for (size_t i = 0; i < ground.size(); ++i)
    xyz.insert(xyz.end(), {ground.xyzi[4 * i], ground.xyzi[4 * i + 1], ground.xyzi[4 * i + 2] - flat.sensor.z});
  const std::vector<int> beam = sim::beams_by_elevation(xyz.data(), static_cast<std::int64_t>(ground.size()), 3, elev, height);
  for (size_t i = 0; i < ground.size(); ++i) {
    const double rho = std::hypot(xyz[3 * i], xyz[3 * i + 1]);
    const auto b = static_cast<size_t>(beam[i]);
    const double e = elev[b] * kPi / 180;
    ASSERT_NEAR(std::atan2(xyz[3 * i + 2] - height[b], rho), e, 1e-4) << "point " << i << ", beam " << b;
    // The range error moves a point along its ray: allow 5 sigma of it, horizontally.
    ASSERT_NEAR(rho, (c.sensor.mount_height + height[b]) / std::tan(-e), 5 * c.sensor.range_noise / std::sin(-e) + 1e-3)
        << "beam " << b;
  }

  // A street frame: the fit over each beam's returns finds its laser's height and elevation.
  const sim::SimFrame f = sim::simulate_frame(c, 3, 0);
  xyz.clear();
  for (size_t i = 0; i < f.points.size(); ++i)
    xyz.insert(xyz.end(), {f.points.xyzi[4 * i], f.points.xyzi[4 * i + 1], f.points.xyzi[4 * i + 2] - sensor_z});
  const auto n = static_cast<std::int64_t>(f.points.size());
  sim::BeamStats s;
  sim::add_beam_frame(s, xyz.data(), n, 3, sim::beams_by_elevation(xyz.data(), n, 3, elev, height));
  int fitted = 0;
  for (const auto& b : s.by_elevation()) {
    if (!b.has_cone() || b.returns < 200) continue;
    ++fitted;
    EXPECT_NEAR(b.origin_height, height[static_cast<size_t>(b.id)], 2e-3) << "beam " << b.id;
    EXPECT_NEAR(b.own_elevation_deg, elev[static_cast<size_t>(b.id)], 0.01) << "beam " << b.id;
  }
  EXPECT_GE(fitted, 50);

  // Without origin heights nothing moves: the kitti_like frame is the one it always was.
  const sim::SimFrame plain = sim::simulate_frame(preset("kitti_like"), 3, 0);
  sim::DomainConfig zero = preset("kitti_like");
  zero.sensor.beam_origin_height.points = {{0, 0.0}};
  EXPECT_EQ(sim::simulate_frame(zero, 3, 0).points.xyzi, plain.points.xyzi);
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

// A sweep from a moving sensor: each firing is cast from where the head is at its time and
// reported from the nominal sensor, so the world shifts by -speed * t in the points. Walls 15 m
// ahead and behind: the forward-facing moment (the labels' time) leaves the front wall in place,
// the rear wall splits at the seam behind the car by speed * period (clockwise head: its left
// half was scanned half a period early, its right half half a period late).
// Calls f(beam, step, hit) for every ray whose first hit is the static scene.
template <class F>
void for_each_static_hit(const sim::CastResult& cast, F f) {
  for (int b = 0; b < cast.beams; ++b)
    for (int a = 0; a < cast.azimuth_steps; ++a) {
      const sim::RayHit& h = cast.hits[static_cast<size_t>(b) * cast.azimuth_steps + a];
      if (h.owner == sim::kHitStatic) f(b, a, h);
    }
}

TEST(SimSweep, AMovingSensorShiftsItsPointsByTheirFiringTimes) {
  sim::DomainConfig c = preset("kitti_like");
  c.sensor.dropout = 0;
  c.sensor.range_noise = 0;
  sim::Scene scene = sim::empty_scene(c, true);
  const double face = 14.9, z = scene.sensor.z;
  for (const double sx : {-1.0, 1.0})
    scene.primitives.push_back(sim::make_box({sx * (face + 0.1), 0, z}, {0.1, 10, 3}, 0, 0.5f, -1));
  auto wall_x = [&](double speed, bool front, bool left) {
    const sim::CastResult cast = sim::cast_rays(scene, c.sensor, {speed, 0});
    double sum = 0;
    int n = 0;
    for_each_static_hit(cast, [&](int b, int a, const sim::RayHit& h) {
      const sim::Vec3 p = scene.sensor + static_cast<double>(h.range) * cast.direction(b, a);
      if ((p.x > 0) != front || std::abs(p.y) > 2 || (p.y > 0) != left) return;
      sum += p.x;
      ++n;
    });
    EXPECT_GT(n, 100);
    return sum / n;
  };
  const double speed = 10, period = c.sensor.sweep_period;
  ASSERT_DOUBLE_EQ(period, 0.1);
  for (const bool left : {true, false}) {
    EXPECT_NEAR(wall_x(0, true, left), face, 1e-4);
    EXPECT_NEAR(wall_x(0, false, left), -face, 1e-4);
    // Within |y| < 2 m of the axis the firing times are within 2.2 % of a period of the moment.
    EXPECT_NEAR(wall_x(speed, true, left), face, 0.025 * speed * period);
  }
  const double rear_left = wall_x(speed, false, true), rear_right = wall_x(speed, false, false);
  EXPECT_NEAR(rear_left, -face + speed * period / 2, 0.03 * speed * period);
  EXPECT_NEAR(rear_right, -face - speed * period / 2, 0.03 * speed * period);
  EXPECT_NEAR(sim::firing_time(0, period), 0, 1e-15);
  EXPECT_NEAR(sim::firing_time(-kPi / 2, period), period / 4, 1e-15);  // the right side: later
}

// A turning sensor: a firing at time t looks yaw_rate * t further round than its reported azimuth
// (the head's frame turns with the car), so a pole at world azimuth A is reported at
// A / (1 - yaw_rate * period / 2 pi); the arc of a barely turning car is the straight path.
TEST(SimSweep, ATurningSensorRotatesItsPointsByTheirFiringTimes) {
  sim::DomainConfig c = preset("kitti_like");
  c.sensor.dropout = 0;
  c.sensor.range_noise = 0;
  sim::Scene scene = sim::empty_scene(c, true);
  const double z = scene.sensor.z;
  for (const double a : {0.0, kPi / 2, -kPi / 2})
    scene.primitives.push_back(sim::make_cylinder({10 * std::cos(a), 10 * std::sin(a), z}, 0.3, 3, 0.5f, -1));
  const double omega = 1.0, period = c.sensor.sweep_period;
  auto reported_azimuth = [&](const sim::CastResult& cast, double world) {
    double sum = 0;
    int n = 0;
    for_each_static_hit(cast, [&](int b, int a, const sim::RayHit&) {
      const sim::Vec3 d = cast.direction(b, a);
      const double az = std::atan2(d.y, d.x);
      if (std::abs(sim::wrap_angle(az - world)) > 0.2) return;
      sum += az;
      ++n;
    });
    EXPECT_GT(n, 50);
    return sum / n;
  };
  sim::SweepMotion turning;
  turning.yaw_rate = omega;
  const sim::CastResult cast = sim::cast_rays(scene, c.sensor, turning);
  const double scale = 1 / (1 - omega * period / (2 * kPi));
  EXPECT_NEAR(reported_azimuth(cast, 0), 0, 2e-3);
  EXPECT_NEAR(reported_azimuth(cast, kPi / 2), kPi / 2 * scale, 2e-3);
  EXPECT_NEAR(reported_azimuth(cast, -kPi / 2), -kPi / 2 * scale, 2e-3);
  EXPECT_GT(kPi / 2 * (scale - 1), 0.02);  // the shift the tolerance has to resolve: 1.4 degrees

  // Speed and a vanishing turn: the arc is the straight sweep's path.
  sim::SweepMotion straight, barely;
  straight.ego_speed = barely.ego_speed = 12;
  barely.yaw_rate = 1e-7;
  const sim::CastResult a = sim::cast_rays(scene, c.sensor, straight), b = sim::cast_rays(scene, c.sensor, barely);
  ASSERT_EQ(a.hits.size(), b.hits.size());
  int compared = 0;
  for (size_t k = 0; k < a.hits.size(); ++k) {
    ASSERT_EQ(a.hits[k].owner, b.hits[k].owner) << "ray " << k;
    if (a.hits[k].owner == sim::kHitNone) continue;
    ASSERT_NEAR(a.hits[k].range, b.hits[k].range, 1e-4) << "ray " << k;
    ++compared;
  }
  EXPECT_GT(compared, 10000);
}

// Travelling objects: a firing at time t meets an object moved by speed x t from its labelled
// place. A car beside the sensor (firings about a quarter period before the forward-facing moment)
// shows up a quarter period's travel behind its box. One straight ahead, crossing against the
// head's clockwise turn, is where its box is but shorter: the beams cross it at the head's speed
// there plus its own. One behind the sensor is cut at the seam where the sweep starts and ends,
// its two halves a whole period apart in time: crossing towards +y they overlap by a period's
// travel, towards -y they part by as much.
TEST(SimSweep, TravellingObjectsAreSeenWhereTheyAreAtEachFiring) {
  sim::DomainConfig c = preset("kitti_like");
  c.sensor.dropout = 0;
  c.sensor.range_noise = 0;
  const double period = c.sensor.sweep_period, speed = 10, z = -1.73 + 0.8;
  auto car_points = [&](double x, double y, double heading, double v) {
    sim::Scene scene = sim::empty_scene(c, true);
    scene.objects.push_back({"Car", {x, y, z, 4.0, 1.8, 1.5, heading}});
    scene.objects.back().speed = v;
    scene.primitives.push_back(sim::make_box({x, y, z}, {2.0, 0.9, 0.75}, heading, 0.5f, 0));
    const sim::CastResult cast = sim::cast_rays(scene, c.sensor, {});
    std::vector<sim::Vec3> pts;
    for (int b = 0; b < cast.beams; ++b)
      for (int a = 0; a < cast.azimuth_steps; ++a) {
        const sim::RayHit& h = cast.hits[static_cast<size_t>(b) * cast.azimuth_steps + a];
        if (h.owner == 0) pts.push_back(scene.sensor + static_cast<double>(h.range) * cast.direction(b, a));
      }
    EXPECT_GT(pts.size(), 100u);
    return pts;
  };
  auto mean_x = [](const std::vector<sim::Vec3>& p) {
    double s = 0;
    for (const auto& q : p) s += q.x;
    return s / static_cast<double>(p.size());
  };
  auto extent_y = [](const std::vector<sim::Vec3>& p) {
    double lo = 1e9, hi = -1e9;
    for (const auto& q : p) lo = std::min(lo, q.y), hi = std::max(hi, q.y);
    return hi - lo;
  };
  // Beside (left, azimuth 90 deg: firings at -period / 4), driving along +x.
  const double side_shift = mean_x(car_points(0, 10, 0, speed)) - mean_x(car_points(0, 10, 0, 0));
  EXPECT_NEAR(side_shift, -speed * period / 4, 0.03 * speed * period);
  // Straight ahead, crossing along +y: the firings that see it are within 1.5 % of a period.
  EXPECT_NEAR(mean_x(car_points(12, 0, kPi / 2, speed)), mean_x(car_points(12, 0, kPi / 2, 0)), 1e-3);
  const double ahead = extent_y(car_points(12, 0, kPi / 2, 0)), head_speed = 2 * kPi / period * 12;
  EXPECT_NEAR(extent_y(car_points(12, 0, kPi / 2, speed)), ahead * head_speed / (head_speed + speed), 0.03);
  // Behind: the half at +y is seen half a period early, the other half half a period late.
  const double behind = extent_y(car_points(-12, 0, kPi / 2, 0));
  // (There the beams cross towards +y: with a car that travels that way each half is longer.)
  EXPECT_NEAR(extent_y(car_points(-12, 0, kPi / 2, speed)),
              behind * head_speed / (head_speed - speed) - speed * period, 0.06 * speed * period);
  EXPECT_NEAR(extent_y(car_points(-12, 0, -kPi / 2, speed)),
              behind * head_speed / (head_speed + speed) + speed * period, 0.06 * speed * period);
}

// Azimuth errors: the firings' azimuths scatter around the grid with the configured spread, and
// every point lies where the ray it reports was cast (the ground plane, for a flat scene).
TEST(SimSweep, AzimuthJitterHasItsSpreadAndPointsFollowTheirRays) {
  sim::DomainConfig c = preset("kitti_like");
  c.sensor.dropout = 0;
  c.sensor.range_noise = 0;
  c.sensor.azimuth_jitter_deg = 0.1;
  const sim::Scene scene = sim::empty_scene(c, true);
  const sim::CastResult cast = sim::cast_rays(scene, c.sensor, {0, 77});
  ASSERT_EQ(cast.azimuth_rad.size(), cast.hits.size());
  double sum = 0, sq = 0;
  int ground = 0;
  for (int b = 0; b < cast.beams; ++b)
    for (int a = 0; a < cast.azimuth_steps; ++a) {
      const size_t ray = static_cast<size_t>(b) * cast.azimuth_steps + a;
      const double grid = -kPi + 2 * kPi * (a + 0.5) / cast.azimuth_steps;
      const double err = (cast.azimuth_rad[ray] - grid) * 180 / kPi;
      sum += err, sq += err * err;
      const sim::RayHit& h = cast.hits[ray];
      if (h.owner != sim::kHitGround) continue;
      const sim::Vec3 p = scene.sensor + static_cast<double>(h.range) * cast.direction(b, a);
      ASSERT_NEAR(p.z, c.sensor.ground_z, 2e-4 * h.range) << "beam " << b << " step " << a;
      ++ground;
    }
  const double n = static_cast<double>(cast.hits.size());
  EXPECT_NEAR(sum / n, 0, 0.005);
  EXPECT_NEAR(std::sqrt(sq / n - (sum / n) * (sum / n)), 0.1, 0.005);
  EXPECT_GT(ground, 50000);
  // The same seed gives the same azimuths, another seed others.
  EXPECT_EQ(sim::cast_rays(scene, c.sensor, {0, 77}).azimuth_rad, cast.azimuth_rad);
  EXPECT_NE(sim::cast_rays(scene, c.sensor, {0, 78}).azimuth_rad, cast.azimuth_rad);
  c.sensor.azimuth_jitter_deg = 0;
  EXPECT_TRUE(sim::cast_rays(scene, c.sensor, {0, 77}).azimuth_rad.empty());
}

// The sweep's keys: read with their ranges, named when wrong; off by default.
TEST(SimSweep, SweepKeysAreReadAndCheckedByName) {
  const std::string base = R"({"name": "t", "sensor": {"beam_blocks": [{"beams": 4, "top_deg": 0, "bottom_deg": -10}] SENSOR},
    "classes": {"Car": {"per_frame": 1, "length": {"mean": 4, "std": 0.1}, "width": {"mean": 2, "std": 0.1},
    "height": {"mean": 1.5, "std": 0.1}}}})";
  auto with = [&](const std::string& extra) {
    std::string s = base;
    s.replace(s.find(" SENSOR"), 7, extra);
    return sim::parse_domain_config(s, "t.json");
  };
  const sim::DomainConfig off = with("");
  EXPECT_FALSE(off.sensor.moves());
  EXPECT_EQ(off.sensor.azimuth_jitter_deg, 0);
  const sim::DomainConfig on =
      with(R"(, "ego_speed": [2, 12], "sweep_period": 0.05, "azimuth_jitter_deg": 0.02)");
  EXPECT_TRUE(on.sensor.moves());
  EXPECT_EQ(on.sensor.ego_speed, (std::array<double, 2>{2, 12}));
  EXPECT_DOUBLE_EQ(on.sensor.sweep_period, 0.05);
  EXPECT_DOUBLE_EQ(on.sensor.azimuth_jitter_deg, 0.02);
  STAL3D_EXPECT_THROWS_WITH(with(R"(, "ego_speed": [5, 2])"), "sensor.ego_speed: expected [min, max] in m/s");
  STAL3D_EXPECT_THROWS_WITH(with(R"(, "azimuth_jitter_deg": 1)"), "sensor.azimuth_jitter_deg: expected a number in [0, 0.2]");
  STAL3D_EXPECT_THROWS_WITH(with(R"(, "sweep_period": 0)"), "sensor.sweep_period: expected a number in [0.01, 1]");
  const sim::DomainConfig turning = with(R"(, "yaw_rate_deg": [-20, 30])");
  EXPECT_TRUE(turning.sensor.turns());
  EXPECT_TRUE(turning.sensor.moves());
  EXPECT_EQ(turning.sensor.yaw_rate_deg, (std::array<double, 2>{-20, 30}));
  EXPECT_FALSE(on.sensor.turns());
  STAL3D_EXPECT_THROWS_WITH(with(R"(, "yaw_rate_deg": [-120, 0])"), "sensor.yaw_rate_deg: expected [min, max] in deg/s");
  const sim::DomainConfig raised = with(R"(, "beam_origin_height": [[0, 0.2], [3, 0.1]])");
  EXPECT_DOUBLE_EQ(raised.sensor.origin_height(0), 0.2);
  EXPECT_DOUBLE_EQ(raised.sensor.origin_height(2), 0.2 - 2 * 0.1 / 3);
  EXPECT_EQ(off.sensor.origin_height(2), 0.0);
  // Below the frame's origin too: a second head stacked under the first (Argoverse 2's).
  EXPECT_DOUBLE_EQ(with(R"(, "beam_origin_height": [[0, -0.2]])").sensor.origin_height(3), -0.2);
  STAL3D_EXPECT_THROWS_WITH(with(R"(, "beam_origin_height": [[0, -1.2]])"), "sensor.beam_origin_height: expected [beam index, value in [-1, 1]] pairs");
  EXPECT_TRUE(off.sensor.ray_drop.dark_ground);
  EXPECT_TRUE(off.sensor.beam_dropout_sectors.empty());
  const sim::DomainConfig sectors = with(R"(, "beam_dropout_sectors": [[], [], [], [[0, 0.2], [3, 0.4]], [], [], [], [[1, 0.5]]])");
  ASSERT_EQ(sectors.sensor.beam_dropout_sectors.size(), 8u);
  EXPECT_DOUBLE_EQ(sectors.sensor.beam_dropout_sectors[3].at(1.5), 0.3);
  EXPECT_TRUE(sectors.sensor.beam_dropout_sectors[0].empty());
  STAL3D_EXPECT_THROWS_WITH(with(R"(, "beam_dropout_sectors": [[], []])"), "sensor.beam_dropout_sectors: expected 8 curves");
  STAL3D_EXPECT_THROWS_WITH(with(R"(, "beam_dropout_sectors": [[], [], [[0, 1.5]], [], [], [], [], []])"),
                            "sensor.beam_dropout_sectors[2]: expected [beam index, value in [0, 1]] pairs");
  EXPECT_FALSE(with(R"(, "ray_drop": {"dark_below": 0.1, "dark_ground": false})").sensor.ray_drop.dark_ground);
  STAL3D_EXPECT_THROWS_WITH(with(R"(, "ray_drop": {"dark_ground": 1})"), "sensor.ray_drop.dark_ground");
}

}  // namespace stal3d::test
