// Clutter and sensor effects of the simulator (issue 24), each against its defining property:
// scattering volumes answer 1 - exp(-sigma L) of the rays that cross them, ray drop follows its
// configured curve, intensity falls with the incidence angle, the clutter lands in the scene and
// out of the objects' way, presets without clutter keep their scenes, and the realism statistics
// count what a hand-made frame holds.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <utility>

#include "sim_support.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/sim/cross_street.h"
#include "stal3d/sim/ray_caster.h"
#include "stal3d/sim/realism_stats.h"
#include "stal3d/sim/road_curve.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/sensor_model.h"
#include "stal3d/sim/simulator.h"
#include "stal3d/sim/street_clutter.h"
#include "stal3d/sim/street_layout.h"
#include "stal3d/sim/volume_scatter.h"
#include "support.h"

namespace stal3d::test {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Share of rays along +x, from the origin, that a volume answers, with the mean depth of the hits.
struct Answer {
  double share = 0, mean_depth = 0;
};
Answer shoot(const sim::Primitive& p, int rays) {
  int hits = 0;
  double depth = 0;
  for (int k = 0; k < rays; ++k) {
    double t = 0;
    float cos_inc = 0;
    if (!sim::scatter_in_volume(p, {0, 0, 0}, {1, 0, 0}, 1e-3, 100, sim::hash_key(7, k, 3), t, cos_inc)) continue;
    EXPECT_GE(t, 10.0);
    EXPECT_LT(t, 11.0);
    EXPECT_GT(cos_inc, 0.0f);
    EXPECT_LE(cos_inc, 1.0f);
    ++hits, depth += t - 10;
  }
  return {double(hits) / rays, hits ? depth / hits : 0};
}

}  // namespace

TEST(SimClutter, SpanOfEachShapeIsItsChord) {
  double a = 0, b = 0;
  const auto sphere = sim::make_ellipsoid({5, 0, 0}, {1, 1, 1}, 0.3, 0.5f, -1);
  ASSERT_TRUE(sim::span(sphere, {0, 0, 0}, {1, 0, 0}, a, b));
  EXPECT_NEAR(a, 4, 1e-9);
  EXPECT_NEAR(b, 6, 1e-9);
  // A box turned by 90 degrees: its 4 m length now lies across the ray, its 1 m width along it.
  const auto box = sim::make_box({10, 0, 0}, {2, 0.5, 1}, M_PI / 2, 0.5f, -1);
  ASSERT_TRUE(sim::span(box, {0, 0, 0}, {1, 0, 0}, a, b));
  EXPECT_NEAR(a, 9.5, 1e-9);
  EXPECT_NEAR(b, 10.5, 1e-9);
  const auto cyl = sim::make_cylinder({0, 3, 0}, 1, 0.5, 0.5f, -1);
  const double s = 1 / std::sqrt(2.0);
  // Diagonal ray through the cylinder's axis at height 0: chord of 2 m in xy.
  ASSERT_TRUE(sim::span(cyl, {-3, 0, 0}, {s, s, 0}, a, b));
  EXPECT_NEAR(b - a, 2, 1e-9);
  EXPECT_FALSE(sim::span(sphere, {0, 0, 0}, {0, 1, 0}, a, b));
  EXPECT_FALSE(sim::span(cyl, {0, 0, 2}, {0, 1, 0}, a, b));  // passes above the top cap
}

TEST(SimClutter, AVolumeAnswersOneMinusExpOfDensityTimesChord) {
  constexpr int kRays = 20000;
  double previous = 0;
  for (const float sigma : {0.2f, 0.7f, 2.0f, 5.0f}) {
    auto p = sim::make_box({10.5, 0, 0}, {0.5, 2, 2}, 0, 0.45f, -1);
    p.density = sigma;
    const Answer a = shoot(p, kRays);
    const double expected = 1 - std::exp(-sigma * 1.0);
    const double sd = std::sqrt(expected * (1 - expected) / kRays);
    EXPECT_NEAR(a.share, expected, 5 * sd + 1e-3) << "sigma " << sigma;
    EXPECT_GT(a.share, previous) << "denser foliage answers more rays";
    previous = a.share;
    // Hits spread through the depth: mean of Exp(sigma) truncated to [0, 1].
    const double mean = 1 / sigma - std::exp(-sigma) / (1 - std::exp(-sigma));
    EXPECT_NEAR(a.mean_depth, mean, 0.02) << "sigma " << sigma;
  }
  // A solid shape (density 0) is not a volume.
  const auto solid = sim::make_box({10.5, 0, 0}, {0.5, 2, 2}, 0, 0.45f, -1);
  EXPECT_EQ(shoot(solid, 100).share, 0.0);
}

TEST(SimClutter, TheCasterSeesThroughAVolumeAndItsDrawsDoNotDependOnTheShapeOrder) {
  sim::DomainConfig c = preset("kitti_like");
  sim::Scene scene = sim::empty_scene(c, true);
  scene.volume_seed = 11;
  auto hedge = sim::make_box({8, 0, scene.sensor.z - 1.0}, {0.5, 20, 1.0}, 0, 0.45f, -1);
  hedge.density = 1.0f;
  const auto wall = sim::make_box({12, 0, scene.sensor.z}, {0.2, 20, 4}, 0, 0.3f, -1);
  scene.primitives = {hedge, wall};
  const sim::CastResult a = sim::cast_rays(scene, c.sensor);
  int in_hedge = 0, on_wall = 0;
  for (const auto& h : a.hits) {
    if (h.owner != sim::kHitStatic) continue;
    if (std::abs(h.reflectivity - 0.45f) < 1e-6f) ++in_hedge;
    else ++on_wall;
  }
  EXPECT_GT(in_hedge, 100);
  EXPECT_GT(on_wall, 100) << "rays through the hedge's gaps reach the wall behind it";
  std::swap(scene.primitives[0], scene.primitives[1]);
  const sim::CastResult b = sim::cast_rays(scene, c.sensor);
  // The hash is keyed by the shape's index, so swapping re-draws, but the statistics stay.
  int in_hedge_b = 0;
  for (const auto& h : b.hits) in_hedge_b += h.owner == sim::kHitStatic && std::abs(h.reflectivity - 0.45f) < 1e-6f;
  EXPECT_NEAR(in_hedge_b, in_hedge, 0.1 * in_hedge + 20);
  // The same scene twice gives the same returns.
  const sim::CastResult again = sim::cast_rays(scene, c.sensor);
  for (size_t k = 0; k < b.hits.size(); ++k) ASSERT_EQ(b.hits[k].range, again.hits[k].range);
}

TEST(SimClutter, RayDropFollowsItsCurve) {
  sim::RayDropOptions o;
  o.range_curve.points = {{30, 0.0}, {60, 0.2}, {100, 0.6}};
  EXPECT_DOUBLE_EQ(sim::ray_drop_probability(o, 0.5, 10), 0.0);
  EXPECT_NEAR(sim::ray_drop_probability(o, 0.5, 45), 0.1, 1e-12);
  EXPECT_NEAR(sim::ray_drop_probability(o, 0.5, 80), 0.4, 1e-12);
  EXPECT_NEAR(sim::ray_drop_probability(o, 0.5, 150), 0.6, 1e-12);
  o.dark_below = 0.2, o.dark_probability = 0.8;
  EXPECT_NEAR(sim::ray_drop_probability(o, 0.1, 10), 0.4, 1e-12);  // half as dark as the limit
  EXPECT_NEAR(sim::ray_drop_probability(o, 0.0, 45), 1 - (1 - 0.8) * (1 - 0.1), 1e-12);
  EXPECT_DOUBLE_EQ(sim::ray_drop_probability(o, 0.3, 10), 0.0);
  // Dark ground loses returns like any dark surface unless the preset spares it; the range loss
  // stays.
  EXPECT_NEAR(sim::ray_drop_probability(o, 0.1, 10, true), 0.4, 1e-12);
  sim::RayDropOptions spared = o;
  spared.dark_ground = false;
  EXPECT_DOUBLE_EQ(sim::ray_drop_probability(spared, 0.1, 10, true), 0.0);
  EXPECT_NEAR(sim::ray_drop_probability(spared, 0.1, 10, false), 0.4, 1e-12);
  EXPECT_NEAR(sim::ray_drop_probability(spared, 0.0, 45, true), 0.1, 1e-12);

  // The sensor model drops returns at that rate (on top of the plain dropout).
  sim::SensorOptions sensor = preset("kitti_like").sensor;
  sensor.dropout = 0.1, sensor.range_noise = 0, sensor.min_power = 0, sensor.ray_drop = o;
  for (const double range : {20.0, 45.0, 80.0}) {
    for (const float rho : {0.05f, 0.5f}) {
      sim::CastResult cast;
      cast.beams = 1, cast.azimuth_steps = 20000, cast.elevation_rad = {0.0f};
      cast.hits.assign(cast.azimuth_steps, sim::RayHit{static_cast<float>(range), rho, 1.0f, sim::kHitStatic});
      std::mt19937_64 rng(3);
      const auto pc = sim::returns_from_hits(cast, {0, 0, 0}, sensor, {}, {}, {}, rng);
      const double kept = (1 - sensor.dropout) * (1 - sim::ray_drop_probability(o, rho, range));
      const double got = double(pc.size()) / cast.azimuth_steps;
      EXPECT_NEAR(got, kept, 5 * std::sqrt(kept * (1 - kept) / cast.azimuth_steps) + 1e-3)
          << "range " << range << " reflectivity " << rho;
    }
  }
  // Dark ground spared: the same dark hits as ground keep all but the plain dropout and the range
  // loss, as static surfaces they still lose the dark share.
  sensor.ray_drop.dark_ground = false;
  for (const std::int32_t owner : {sim::kHitGround, sim::kHitStatic}) {
    sim::CastResult cast;
    cast.beams = 1, cast.azimuth_steps = 20000, cast.elevation_rad = {-0.1f};
    cast.hits.assign(cast.azimuth_steps, sim::RayHit{20.0f, 0.05f, 1.0f, owner});
    std::mt19937_64 rng(3);
    const auto pc = sim::returns_from_hits(cast, {0, 0, 0}, sensor, {}, {}, {}, rng);
    const double kept = (1 - sensor.dropout) * (owner == sim::kHitGround ? 1.0 : 1 - 0.8 * (1 - 0.05 / 0.2));
    const double got = double(pc.size()) / cast.azimuth_steps;
    EXPECT_NEAR(got, kept, 5 * std::sqrt(kept * (1 - kept) / cast.azimuth_steps) + 1e-3) << "owner " << owner;
  }
}

// By sector: beam 0 loses 60 % of its returns ahead-left (sector 4) and nothing elsewhere, on top
// of a 10 % loss all round from beam_dropout.
TEST(SimClutter, SectorBeamDropoutLosesReturnsWhereItsCurveSays) {
  sim::SensorOptions sensor = preset("kitti_like").sensor;
  sensor.dropout = 0, sensor.range_noise = 0, sensor.min_power = 0;
  sensor.beam_dropout.points = {{0, 0.1}};
  sensor.beam_dropout_sectors.assign(sim::SensorOptions::kBeamSectors, {});
  sensor.beam_dropout_sectors[4].points = {{0, 0.6}, {1, 0.0}};
  sim::CastResult cast;
  cast.beams = 2, cast.azimuth_steps = 16000, cast.elevation_rad = {0.0f, -0.02f};
  cast.hits.assign(static_cast<size_t>(cast.beams) * cast.azimuth_steps, sim::RayHit{10, 0.5f, 1.0f, sim::kHitStatic});
  std::mt19937_64 rng(4);
  const auto pc = sim::returns_from_hits(cast, {0, 0, 0}, sensor, {}, {}, {}, rng);
  std::vector<std::array<int, 8>> kept(2, std::array<int, 8>{});
  for (size_t i = 0; i < pc.size(); ++i) {
    const double x = pc.xyzi[4 * i], y = pc.xyzi[4 * i + 1], z = pc.xyzi[4 * i + 2];
    const int beam = z < -0.1 ? 1 : 0;
    ++kept[static_cast<size_t>(beam)][static_cast<size_t>(sim::SensorOptions::sector_of(std::atan2(y, x)))];
  }
  const double per_sector = cast.azimuth_steps / 8.0;
  for (int b = 0; b < 2; ++b) {
    for (int k = 0; k < 8; ++k) {
      const double expected = 0.9 * (b == 0 && k == 4 ? 0.4 : 1.0);
      const double got = kept[static_cast<size_t>(b)][static_cast<size_t>(k)] / per_sector;
      EXPECT_NEAR(got, expected, 5 * std::sqrt(expected * (1 - expected) / per_sector) + 1e-3)
          << "beam " << b << ", sector " << k;
    }
  }
  EXPECT_EQ(sim::SensorOptions::sector_of(-3.14159265358979), 0);
  EXPECT_EQ(sim::SensorOptions::sector_of(0.0), 4);
  EXPECT_EQ(sim::SensorOptions::sector_of(-0.01), 3);
  EXPECT_EQ(sim::SensorOptions::sector_of(3.14159265358979), 7);
}

TEST(SimClutter, BeamDropoutFollowsItsCurveOverTheBeams) {
  sim::SensorOptions sensor = preset("kitti_like").sensor;
  sensor.dropout = 0, sensor.range_noise = 0, sensor.min_power = 0;
  sensor.beam_dropout.points = {{0, 0.0}, {3, 0.6}};  // beam b loses 20 b % of its returns
  sim::CastResult cast;
  cast.beams = 4, cast.azimuth_steps = 20000, cast.elevation_rad = {0.02f, 0.0f, -0.02f, -0.04f};
  cast.hits.assign(static_cast<size_t>(cast.beams) * cast.azimuth_steps, sim::RayHit{10, 0.5f, 1.0f, sim::kHitStatic});
  std::mt19937_64 rng(4);
  const auto pc = sim::returns_from_hits(cast, {0, 0, 0}, sensor, {}, {}, {}, rng);
  std::vector<int> kept(cast.beams, 0);
  for (size_t i = 0; i < pc.size(); ++i) {
    const double e = std::atan2(pc.xyzi[4 * i + 2], std::hypot(pc.xyzi[4 * i], pc.xyzi[4 * i + 1]));
    int beam = 0;
    for (int b = 1; b < cast.beams; ++b)
      if (std::abs(cast.elevation_rad[b] - e) < std::abs(cast.elevation_rad[beam] - e)) beam = b;
    ++kept[beam];
  }
  for (int b = 0; b < cast.beams; ++b) {
    const double expected = 1 - 0.2 * b, got = double(kept[b]) / cast.azimuth_steps;
    EXPECT_NEAR(got, expected, 5 * std::sqrt(expected * (1 - expected) / cast.azimuth_steps) + 1e-3) << "beam " << b;
  }
}

TEST(SimClutter, IntensityFallsWithIncidenceAngleAndRange) {
  sim::SensorOptions sensor = preset("kitti_like").sensor;
  sensor.dropout = 0, sensor.range_noise = 0, sensor.min_power = 0, sensor.intensity_noise = 0;
  sensor.incidence_weight = 0.5;
  sensor.intensity_range.points = {{20, 1.0}, {60, 0.0}};
  sim::CastResult cast;
  cast.beams = 1, cast.azimuth_steps = 4, cast.elevation_rad = {0.0f};
  cast.hits = {{10, 0.4f, 1.0f, sim::kHitStatic}, {10, 0.4f, 0.5f, sim::kHitStatic},
               {10, 0.4f, 0.1f, sim::kHitStatic}, {40, 0.4f, 1.0f, sim::kHitStatic}};
  std::mt19937_64 rng(1);
  const auto pc = sim::returns_from_hits(cast, {0, 0, 0}, sensor, {}, {}, {}, rng);
  ASSERT_EQ(pc.size(), 4u);
  const auto I = [&](int k) { return pc.xyzi[4 * k + 3]; };
  EXPECT_GT(I(0), I(1));
  EXPECT_GT(I(1), I(2));
  EXPECT_NEAR(I(1) / I(0), (0.5 + 0.5 * 0.5) / 1.0, 1e-5);
  EXPECT_NEAR(I(3) / I(0), 0.5, 1e-5);  // 40 m: half way down the curve
  EXPECT_NEAR(I(0), std::sqrt(0.4), 1e-5);
}

TEST(SimClutter, PresetsWithoutClutterKeepTheirScenes) {
  // Clutter keys at their defaults draw nothing: the scene is the one the preset always made.
  sim::DomainConfig plain = preset("kitti_like"), zeros = plain;
  zeros.scene.clutter.foliage_density = {2, 3};  // a range alone adds nothing
  std::mt19937_64 r1(5), r2(5);
  const sim::Scene a = sim::generate_scene(plain, r1), b = sim::generate_scene(zeros, r2);
  ASSERT_EQ(a.primitives.size(), b.primitives.size());
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t k = 0; k < a.objects.size(); ++k) EXPECT_EQ(a.objects[k].box, b.objects[k].box);
  EXPECT_EQ(r1(), r2());
  EXPECT_EQ(a.volume_seed, 0u);
}

TEST(SimClutter, AnUrbanSceneHasItsClutterAndObjectsStayClearOfIt) {
  const sim::DomainConfig urban = preset("kitti_like_urban");
  ASSERT_TRUE(urban.scene.clutter.any());
  const sim::SensorOptions base = preset("kitti_like").sensor;
  EXPECT_EQ(urban.sensor.elevations_deg().size(), base.elevations_deg().size()) << "_base_ brings the sensor";
  EXPECT_EQ(urban.sensor.mount_height, base.mount_height) << "_base_ brings the sensor";
  EXPECT_EQ(urban.sensor.range_noise, base.range_noise) << "_base_ brings the sensor";
  int volumes = 0, glass = 0, scenes = 0;
  for (uint64_t seed = 1; seed <= 4; ++seed, ++scenes) {
    std::mt19937_64 rng(seed);
    const sim::Scene s = sim::generate_scene(urban, rng);
    EXPECT_NE(s.volume_seed, 0u);
    for (const auto& p : s.primitives) {
      volumes += p.density > 0;
      glass += p.owner < 0 && p.reflectivity < 0.05f;
    }
    // No hedge or bush stands in a labelled object's centre column (tree crowns may overhang).
    for (const auto& o : s.objects) {
      for (const auto& p : s.primitives) {
        if (p.owner >= 0 || p.density <= 0 || p.centre.z > urban.sensor.ground_z + 2) continue;
        double a = 0, b = 0;
        const bool through = sim::span(p, {o.box[0], o.box[1], o.box[2] - 5}, {0, 0, 1}, a, b);
        EXPECT_FALSE(through && b > 0 && a < 10) << o.cls << " at " << o.box[0] << ", " << o.box[1];
      }
    }
  }
  EXPECT_GT(volumes, 4 * scenes);
  EXPECT_GT(glass, 10 * scenes);
}

// Verges: grass mounds 0.3-1.5 m high behind the sidewalks. Seen from above, each rises from the
// ground to its top within that range, nothing of it stands over the sidewalk or the road, and
// the draws only happen when a preset asks (PresetsWithoutClutterKeepTheirScenes).
TEST(SimClutter, VergesRiseBehindTheSidewalks) {
  sim::DomainConfig c = preset("kitti_like");
  c.scene.clutter.verges_per_100m = 8;
  const sim::Street st = sim::street_of(c.scene);
  int verges = 0;
  for (std::uint64_t seed = 0; seed < 4; ++seed) {
    std::mt19937_64 rng(seed);
    const sim::Scene scene = sim::generate_scene(c, rng);
    const sim::Ground& g = scene.ground;
    for (const sim::Primitive& p : scene.primitives) {
      // A verge: a solid grass ellipsoid whose centre lies below the ground (crowns sit above it).
      if (p.shape != sim::Shape::Ellipsoid || p.owner >= 0 || p.density > 0 ||
          p.centre.z >= g.height(p.centre.x, p.centre.y))
        continue;
      ++verges;
      EXPECT_FLOAT_EQ(p.reflectivity, sim::kFoliageReflectivity);
      auto top_above_ground = [&](double x, double y) {
        double t;
        sim::Vec3 n;
        const sim::Vec3 from{x, y, g.height(x, y) + 10};
        return sim::intersect(p, from, {0, 0, -1}, 1e-6, 20, t, n) ? 10 - t : -1.0;
      };
      const double top = top_above_ground(p.centre.x, p.centre.y);
      EXPECT_GE(top, 0.3 - 1e-6);
      EXPECT_LE(top, 1.5 + 0.02);  // the ground's slope under the cap
      const int side = p.centre.y > 0 ? 1 : -1;
      const double walk_edge = st.behind_kerb(side, st.walk_width);
      EXPECT_GT(side * (p.centre.y - walk_edge), 0) << "a verge's centre on the street";
      for (double dx = -p.half.x; dx <= p.half.x; dx += 0.25) {
        const double x = p.centre.x + dx;
        for (const double y : {walk_edge - side * 0.01, st.behind_kerb(side, 0.5 * st.walk_width), 0.0})
          EXPECT_LT(top_above_ground(x, y), 0.0) << "seed " << seed << ": a verge over the sidewalk or road at "
                                                 << x << ", " << y;
      }
    }
  }
  EXPECT_GE(verges, 20);  // 8 per 100 m over 180 m, four scenes
}

TEST(SimClutter, GroundMaterialsArePatchesInTheirRange) {
  sim::Ground g;
  EXPECT_EQ(g.reflectivity_at(3.2, -1.0, 0.15f), 0.15f) << "no patches: the asphalt everywhere";
  g.patch = 4, g.reflectivity_lo = 0.03f, g.reflectivity_hi = 0.18f, g.seed = 9;
  double sum = 0, sum_sq = 0;
  int n = 0;
  for (int i = -20; i < 20; ++i) {
    for (int j = -20; j < 20; ++j) {
      const float r = g.reflectivity_at(4 * i + 0.5, 4 * j + 0.5, 0.15f);
      ASSERT_GE(r, 0.03f);
      ASSERT_LE(r, 0.18f);
      EXPECT_EQ(r, g.reflectivity_at(4 * i + 3.5, 4 * j + 3.9, 0.15f)) << "one value per patch";
      sum += r, sum_sq += double(r) * r, ++n;
    }
  }
  // Uniform over the range: mean (lo + hi) / 2, variance (hi - lo)^2 / 12.
  const double mean = sum / n, var = sum_sq / n - mean * mean;
  EXPECT_NEAR(mean, 0.105, 0.01);
  EXPECT_NEAR(var, 0.15 * 0.15 / 12, 0.0006);
  // The scene draws the patches' seed only when a preset asks for materials.
  sim::DomainConfig c = preset("kitti_like");
  c.scene.ground_patch = 4;
  std::mt19937_64 rng(2);
  const sim::Scene s = sim::generate_scene(c, rng);
  EXPECT_EQ(s.ground.patch, 4);
  EXPECT_NE(s.ground.seed, 0u);
}

TEST(SimClutter, FacadeWindowsFillTheirBays) {
  std::mt19937_64 rng(1);
  std::vector<sim::Primitive> panes;
  // 24 m block, 12 m high: 10 bays on the 3 floors whose panes end below 10 m.
  sim::add_facade_windows(1.0, 0.0, sim::FacadeFace::along_x(0, 24, -7, -1, -1.73, 12), rng, panes);
  EXPECT_EQ(panes.size(), 30u);
  for (const auto& p : panes) {
    EXPECT_GT(p.centre.y, -7.0) << "in front of a right-side face (the road is at +y)";
    EXPECT_LT(p.centre.y - p.half.y, -7.0 + 0.05);
    EXPECT_GE(p.centre.x - p.half.x, 0.0);
    EXPECT_LE(p.centre.x + p.half.x, 24.0);
  }
  panes.clear();
  sim::add_facade_windows(0.0, 0.0, sim::FacadeFace::along_x(0, 24, -7, -1, -1.73, 12), rng, panes);
  EXPECT_TRUE(panes.empty());
}

// Doors take ground-floor bays: each stands on the ground (the block's foot is 1 m below it), is
// 0.9-1.3 m wide and 2.0-2.4 m high, in front of the face; the bays above keep their panes.
TEST(SimClutter, FacadeDoorsStandOnTheGroundInTheGroundFloorBays) {
  std::mt19937_64 rng(3);
  std::vector<sim::Primitive> parts;
  const double bottom = -1.73, ground = bottom + 1.0;
  sim::add_facade_windows(1.0, 1.0, sim::FacadeFace::along_x(0, 24, -7, -1, bottom, 12), rng, parts);
  ASSERT_EQ(parts.size(), 30u) << "10 doors below 20 panes";
  int doors = 0;
  for (const auto& p : parts) {
    EXPECT_GT(p.centre.y, -7.0);
    EXPECT_LT(p.centre.y - p.half.y, -7.0 + 0.05);
    if (p.centre.z - p.half.z > ground + 1e-9) continue;  // a pane
    ++doors;
    EXPECT_NEAR(p.centre.z - p.half.z, ground, 1e-9) << "a door stands on the ground";
    EXPECT_GE(2 * p.half.x, 0.9 - 1e-9);
    EXPECT_LE(2 * p.half.x, 1.3 + 1e-9);
    EXPECT_GE(2 * p.half.z, 2.0 - 1e-9);
    EXPECT_LE(2 * p.half.z, 2.4 + 1e-9);
    EXPECT_GE(p.reflectivity, 0.03f - 1e-6f);
    EXPECT_LE(p.reflectivity, 0.3f + 1e-6f);
  }
  EXPECT_EQ(doors, 10);
  // Doors without windows: the ground floor only.
  parts.clear();
  sim::add_facade_windows(0.0, 1.0, sim::FacadeFace::along_x(0, 24, -7, -1, bottom, 12), rng, parts);
  EXPECT_EQ(parts.size(), 10u);
  // A share of the bays: about door_fraction of many ground floors, the rest glazed.
  parts.clear();
  for (int k = 0; k < 100; ++k)
    sim::add_facade_windows(1.0, 0.25, sim::FacadeFace::along_x(0, 24, -7, -1, bottom, 3.6), rng, parts);
  ASSERT_EQ(parts.size(), 1000u) << "one floor of 10 bays, each a door or a pane";
  const long n_doors = std::count_if(parts.begin(), parts.end(), [&](const sim::Primitive& p) {
    return std::abs(p.centre.z - p.half.z - ground) < 1e-9;
  });
  EXPECT_NEAR(n_doors / 1000.0, 0.25, 0.045);  // 3.3 standard deviations of a binomial share
  // Without doors, the panes are drawn as before: same count and places from the same stream.
  std::mt19937_64 r1(9), r2(9);
  std::vector<sim::Primitive> a, b;
  sim::add_facade_windows(0.5, 0.0, sim::FacadeFace::along_x(0, 24, -7, -1, bottom, 12), r1, a);
  sim::add_facade_windows(0.5, 0.0, sim::FacadeFace::along_x(0, 24, -7, -1, bottom, 12), r2, b);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(r1(), r2());
}


// A face in any direction gets the bays a face along x gets, turned with it: from the same draws,
// each part sits at the same place along the face, 3 cm out along its normal, at the same height
// and size, and turned to the face's direction.
TEST(SimClutter, FacadeWindowsFollowAFaceOfAnyDirection) {
  const double bottom = -1.73, angle = 0.52;
  const double ux = std::cos(angle), uy = std::sin(angle);
  for (const double normal : {1.0, -1.0}) {  // the street on the face's left, then on its right
    const sim::FacadeFace turned{3.0, -2.0, ux, uy, -normal * uy, normal * ux, 24, bottom, 12};
    std::mt19937_64 r1(5), r2(5);
    std::vector<sim::Primitive> straight, parts;
    // Along x from 0, facing +y: along and out are then x and y - face_y.
    sim::add_facade_windows(0.7, 0.3, sim::FacadeFace::along_x(0, 24, 0, -1, bottom, 12), r1, straight);
    sim::add_facade_windows(0.7, 0.3, turned, r2, parts);
    ASSERT_EQ(parts.size(), straight.size());
    ASSERT_GT(parts.size(), 10u);
    for (size_t i = 0; i < parts.size(); ++i) {
      const sim::Primitive &p = parts[i], &q = straight[i];
      const double dx = p.centre.x - turned.x0, dy = p.centre.y - turned.y0;
      EXPECT_NEAR(dx * ux + dy * uy, q.centre.x, 1e-9) << "along the face";
      EXPECT_NEAR(dx * turned.nx + dy * turned.ny, 0.03, 1e-9) << "just in front of it";
      EXPECT_NEAR(q.centre.y, 0.03, 1e-12);
      EXPECT_EQ(p.centre.z, q.centre.z);
      EXPECT_EQ(p.half.x, q.half.x);
      EXPECT_EQ(p.half.z, q.half.z);
      EXPECT_EQ(p.reflectivity, q.reflectivity);
      EXPECT_NEAR(p.yaw, angle, 1e-12) << "its width along the face";
      EXPECT_GE(q.centre.x - q.half.x, 0.0);
      EXPECT_LE(q.centre.x + q.half.x, 24.0);
    }
    EXPECT_EQ(r1(), r2()) << "the same draws";
  }
}

// The cross street's facades are glazed as the main street's are: a ray from its axis across to
// either side, at a floor's pane height, meets a glass pane a few centimetres before the block face
// behind the sidewalk; with the preset's windows off, the face itself.
TEST(SimCrossStreet, CrossStreetFacadesHavePanesAndDoors) {
  sim::DomainConfig c = preset("kitti_like_urban");
  c.scene.intersection_prob = 1;
  c.scene.curve_prob = 0;
  c.scene.intersection_angle_deg = {60, 60};
  const sim::Street st = sim::street_of(c.scene);
  const double half = c.scene.lanes * c.scene.lane_width / 2, walk = c.scene.sidewalk_width;
  int panes = 0, faces = 0, doors = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    for (const double window : {1.0, 0.0}) {
      c.scene.clutter.window_fraction = window;
      c.scene.clutter.door_fraction = window;
      std::mt19937_64 rng(seed);
      const sim::Scene s = sim::generate_scene(c, rng);
      ASSERT_FALSE(std::isnan(s.cross_street_x));
      const double theta = s.cross_street_angle;
      const sim::Vec3 u{std::cos(theta), std::sin(theta), 0}, w{std::sin(theta), -std::cos(theta), 0};
      for (double y = 12; y < 40; y += 3)
        for (const double sx : {-1.0, 1.0}) {
          const double along = (st.road_left + y) / u.y;  // on the axis, where it is y metres past the road
          const sim::Vec3 o{s.cross_street_x + along * u.x, along * u.y, 0};
          const double ground = s.ground.height(o.x, o.y);
          // The first floor above the ground floor: pane centres 4.2 m above the blocks' ground.
          const sim::Vec3 from{o.x, o.y, ground + 4.2}, dir{sx * w.x, sx * w.y, 0};
          double dist;
          const sim::Primitive* first = first_static_hit(s, from, dir, 30, dist);
          if (!first || dist < half + walk) continue;  // a gap in the row, a tree or a sign
          const bool pane = first->reflectivity == 0.03f && first->half.y < 0.05;
          if (window == 1) {
            panes += pane;
            if (!pane) continue;  // the wall between two panes
            EXPECT_NEAR(first->yaw, theta, 1e-9) << "seed " << seed << ": a pane across the street's axis";
            // Behind it, within 6 cm, the block's face.
            const sim::Vec3 behind{from.x + dir.x * (dist + 0.041), from.y + dir.y * (dist + 0.041), from.z};
            double gap;
            const sim::Primitive* wall = first_static_hit(s, behind, dir, 1, gap);
            ASSERT_NE(wall, nullptr);
            EXPECT_LT(gap, 0.03) << "seed " << seed << ": a pane standing off its face";
            EXPECT_GT(wall->half.x, 3.0) << "the block (8 m deep) behind the pane";
          } else {
            faces += !pane;
            EXPECT_FALSE(pane) << "seed " << seed << ": no panes when the preset has none";
          }
        }
      if (window == 1)
        for (const auto& p : s.primitives)  // doors: standing on the ground, turned to the axis
          if (p.owner < 0 && std::abs(p.yaw - theta) < 1e-9 && p.half.y < 0.05 && p.half.z > 0.99) {
            ++doors;
            EXPECT_NEAR(p.centre.z - p.half.z, s.ground.height(p.centre.x, p.centre.y), 0.35);
          }
    }
  }
  EXPECT_GT(panes, 20);
  EXPECT_GT(faces, 20);
  EXPECT_GT(doors, 20);
}

// Parked bicycles, mopeds and kick scooters: unlabelled parts standing on the sidewalk (their wheels touch
// its top), inside the footprint each reserves, and no labelled object placed into it.
TEST(SimClutter, ParkedTwoWheelersStandOnTheSidewalk) {
  const char* const names[] = {"bicycles", "mopeds", "kick scooters"};
  for (const int kind : {0, 1, 2}) {
    sim::DomainConfig c = preset("kitti_like");
    auto& clutter = c.scene.clutter;
    (kind == 0 ? clutter.parked_bicycles_per_100m
               : kind == 1 ? clutter.parked_mopeds_per_100m : clutter.parked_kick_scooters_per_100m) = 10;
    const sim::Street st = sim::street_of(c.scene);
    sim::DomainConfig plain = preset("kitti_like");
    int wheels = 0;
    for (std::uint64_t seed = 0; seed < 3; ++seed) {
      std::mt19937_64 rng(seed), rng_plain(seed);
      const sim::Scene scene = sim::generate_scene(c, rng);
      const sim::Scene before = sim::generate_scene(plain, rng_plain);
      const sim::Ground& g = scene.ground;
      // The two-wheelers' parts are the primitives the plain scene lacks: ellipsoid wheels of the
      // kind's radius, thin across their axis.
      const double r = kind == 0 ? 0.33 : kind == 1 ? 0.23 : 0.1;
      std::vector<sim::Primitive> wheel;
      for (const auto& p : scene.primitives)
        if (p.shape == sim::Shape::Ellipsoid && p.owner < 0 && std::abs(p.half.x - r) < 1e-9 && std::abs(p.half.z - r) < 1e-9)
          wheel.push_back(p);
      EXPECT_GT(scene.primitives.size(), before.primitives.size());
      for (const auto& w : wheel) {
        ++wheels;
        const int side = w.centre.y > 0 ? 1 : -1;
        // The wheel's ends along its own axis (yaw), seen across the street.
        const double reach = std::abs(std::sin(w.yaw)) * w.half.x + std::abs(std::cos(w.yaw)) * w.half.y;
        EXPECT_GT(side * (w.centre.y - st.behind_kerb(side, 0)) - reach, 0) << "a wheel over the road";
        EXPECT_LT(side * (w.centre.y - st.behind_kerb(side, st.walk_width)) + reach, 0) << "a wheel behind the sidewalk";
        const double top = g.height(w.centre.x, w.centre.y) + c.scene.kerb_height;
        EXPECT_NEAR(w.centre.z - w.half.z, top, 0.03) << "a wheel off the sidewalk's top";
      }
      // No labelled object shares a wheel's place.
      for (const auto& o : scene.objects)
        for (const auto& w : wheel)
          EXPECT_GT(std::hypot(o.box[0] - w.centre.x, o.box[1] - w.centre.y), 0.5) << o.cls;
    }
    // 10 per 100 m over 180 m, two wheels each, three scenes.
    EXPECT_GE(wheels, 2 * 30) << names[kind];
  }
}

TEST(SimClutter, RealismStatisticsCountAHandMadeFrame) {
  std::vector<float> pts;
  auto add = [&](float x, float y, float z, float i) { pts.insert(pts.end(), {x, y, z, i}); };
  // Ground: a 1 m grid over x in [5, 25), |y| < 3 (inside the 45 degree view from x = 5 on).
  int ground = 0, ground_near = 0;
  for (int x = 5; x < 25; ++x) {
    for (int y = -2; y <= 2; ++y) {
      add(x + 0.5f, float(y), -1.73f, 0.05f);
      ++ground, ground_near += x + 0.5 < 10 || std::hypot(x + 0.5, y) < 10;
    }
  }
  // A car-sized box with 40 points, a wall of 30 points (2 m above the ground), 10 points behind.
  for (int k = 0; k < 40; ++k) add(15.0f + 0.05f * k, 0.2f, -1.0f, 0.55f);
  for (int k = 0; k < 30; ++k) add(20.0f, -2.0f + 0.1f * k, 0.5f, 0.95f);
  for (int k = 0; k < 10; ++k) add(-5.0f, 0.0f, -1.73f, 0.5f);
  sim::RealismStats s = sim::make_realism_stats();
  sim::add_realism_frame(s, pts.data(), static_cast<int64_t>(pts.size() / 4), {{16, 0, -0.9, 4, 2, 1.6, 0}});
  EXPECT_EQ(s.points, ground + 70);
  EXPECT_EQ(s.in_boxes, 40);
  EXPECT_EQ(s.background, 30);
  EXPECT_EQ(s.ground, ground);
  EXPECT_NEAR(s.background_share(), 30.0 / (ground + 70), 1e-12);
  EXPECT_EQ(s.ground_by_range[0], ground_near);
  const double sector_area = 0.25 * M_PI * 100;  // a quarter of the 10 m disc
  EXPECT_NEAR(s.ground_density()[0], ground_near / sector_area, 1e-12);
  EXPECT_EQ(s.intensity[0], ground);
  EXPECT_EQ(s.intensity[5], 40);
  EXPECT_EQ(s.intensity[9], 30);
}

TEST(SimClutter, ClutterRaisesTheBackgroundShareOfSimulatedFrames) {
  // The same seeds and sensor with and without the urban street clutter: more of the view is
  // background (the urban sensor's ray drop is left out: it thins background and ground alike).
  sim::DomainConfig plain_cfg = preset("kitti_like"), urban_cfg = plain_cfg;
  urban_cfg.scene.clutter = preset("kitti_like_urban").scene.clutter;
  // Furniture and vegetation in front of the facades; see-through crowns and glass (which trade
  // background returns for sky and holes) are left out of this comparison.
  urban_cfg.scene.clutter.volumetric_crowns = false;
  urban_cfg.scene.clutter.window_fraction = 0;
  sim::RealismStats plain = sim::make_realism_stats(), urban = sim::make_realism_stats();
  for (const auto& [cfg, stats] : {std::pair{&plain_cfg, &plain}, std::pair{&urban_cfg, &urban}}) {
    const sim::DomainConfig& c = *cfg;
    for (uint64_t seed = 1; seed <= 3; ++seed) {
      std::mt19937_64 rng(seed);
      const sim::Scene scene = sim::generate_scene(c, rng);
      const auto cast = sim::cast_rays(scene, c.sensor);
      const auto pc = sim::returns_from_hits(cast, scene.sensor, c.sensor, c.rain, c.fog, {}, rng);
      std::vector<std::array<double, 7>> boxes;
      for (const auto& o : scene.objects) boxes.push_back(o.box);
      sim::add_realism_frame(*stats, pc.xyzi.data(), static_cast<int64_t>(pc.size()), boxes);
    }
  }
  EXPECT_GT(urban.background_share(), plain.background_share() + 0.02);
}

TEST(SimClutter, BadClutterAndRayDropValuesAreNamed) {
  const std::string head = R"({"name": "d", "sensor": {"beam_blocks": [{"beams": 4, "top_deg": 2, "bottom_deg": -20}])";
  const std::string classes = R"(, "classes": {"Car": {"per_frame": 1, "length": {"mean": 4, "std": 0.2}, "width": {"mean": 1.8, "std": 0.1}, "height": {"mean": 1.5, "std": 0.1}}}})";
  // (what follows the sensor's beams, the error it must give)
  const std::pair<const char*, const char*> cases[] = {
      {R"(, "ray_drop": {"range_curve": [[50, 0.1], [40, 0.2]]}})", "d.json: sensor.ray_drop.range_curve: expected increasing range m values"},
      {R"(, "ray_drop": {"range_curve": [[50, 1.5]]}})", "d.json: sensor.ray_drop.range_curve: expected [range m, value in [0, 1]] pairs"},
      {R"(}, "scene": {"clutter": {"foliage_density": [3, 1]}})", "d.json: scene.clutter.foliage_density: expected [min, max]"},
      {R"(}, "scene": {"clutter": {"hedge_per_100m": 3}})", "d.json: scene.clutter.hedge_per_100m: unknown key"},
      {R"(}, "scene": {"clutter": {"verges_per_100m": -1}})", "d.json: scene.clutter.verges_per_100m: expected a number in [0, 100], got -1"},
      {R"(}, "scene": {"clutter": {"door_fraction": 1.5}})", "d.json: scene.clutter.door_fraction: expected a number in [0, 1], got 1.5"},
      {R"(}, "scene": {"clutter": {"parked_mopeds_per_100m": 200}})",
       "d.json: scene.clutter.parked_mopeds_per_100m: expected a number in [0, 100], got 200"},
  };
  for (const auto& [body, message] : cases) STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(head + body + classes, "d.json"), message);
  const sim::DomainConfig two_wheelers = sim::parse_domain_config(
      head + R"(}, "scene": {"clutter": {"parked_kick_scooters_per_100m": 3, "door_fraction": 0.2}})" + classes, "d.json");
  EXPECT_EQ(two_wheelers.scene.clutter.parked_kick_scooters_per_100m, 3);
  EXPECT_EQ(two_wheelers.scene.clutter.door_fraction, 0.2);
  EXPECT_TRUE(two_wheelers.scene.clutter.any());
}



// An intersection, at right angles or at an angle: the cross street's road is open beside the main
// street (no kerb, pole, tree, hedge or facade on it), its own facades stand beside it, the main
// street's facades and sidewalks stop at it, and a share of the cars drive on it along its axis.
// The checks work in the cross street's own frame: `along` its axis from where it crosses y = 0,
// `lateral` metres across it.
TEST(SimCrossStreet, ACrossStreetIsOpenAndLinedAndCarsDriveOnIt) {
  sim::DomainConfig c = preset("kitti_like_urban");
  c.scene.intersection_prob = 1;
  c.scene.cross_traffic_share = 0.5;
  c.scene.curve_prob = 0;  // the checks below are in the straight street's coordinates
  const sim::Street st = sim::street_of(c.scene);
  int oblique = 0;
  for (const std::array<double, 2> angles : {std::array<double, 2>{90, 90}, std::array<double, 2>{50, 130}}) {
    c.scene.intersection_angle_deg = angles;
    int crossing_cars = 0, cars = 0;
    for (std::uint64_t seed = 1; seed <= 6; ++seed) {
      std::mt19937_64 rng(seed);
      const sim::Scene s = sim::generate_scene(c, rng);
      ASSERT_FALSE(std::isnan(s.cross_street_x));
      const double x0 = s.cross_street_x, theta = s.cross_street_angle, half = c.scene.lanes * c.scene.lane_width / 2;
      ASSERT_GE(theta, angles[0] * kPi / 180 - 1e-12);
      ASSERT_LE(theta, angles[1] * kPi / 180 + 1e-12);
      oblique += std::abs(theta - kPi / 2) > 0.2;
      const sim::Vec3 u{std::cos(theta), std::sin(theta), 0}, w{std::sin(theta), -std::cos(theta), 0};
      auto at = [&](double along, double lateral, double z) {
        return sim::Vec3{x0 + along * u.x + lateral * w.x, along * u.y + lateral * w.y, z};
      };
      auto along_at_y = [&](double y, double lateral) { return (y - lateral * w.y) / u.y; };
      const double z = c.sensor.ground_z;
      for (const int side : {-1, 1}) {
        // Down onto the cross road beside the main street: only ground (and objects) below.
        for (double y = 2; y < 40; y += 1.5) {
          const double yy = side < 0 ? st.road_right - y : st.road_left + y;
          for (const double l : {-half + 0.3, 0.0, half - 0.3})
            EXPECT_LT(first_static(s, at(along_at_y(yy, l), l, z + 30), {0, 0, -1}, 40), 0)
                << "seed " << seed << ": something static stands on the cross road at lateral " << l << ", y " << yy;
        }
        // Along the cross street's axis, out of the main road: open for 30 m (a straight street would
        // meet the facade within its sidewalk and setback, under 10 m).
        const double y_edge = side < 0 ? st.road_right : st.road_left;
        const double open = first_static(s, at(along_at_y(y_edge, 0), 0, z + 2), side * u, 30);
        EXPECT_LT(open, 0) << "seed " << seed << " side " << side << " angle " << theta;
      }
      // Beside the cross street, 10-40 m out: its sidewalk at the road's edge, a facade (or a gap) behind.
      int facades = 0;
      for (double y = 10; y < 40; y += 2)
        for (const double sx : {-1.0, 1.0}) {
          const double t = first_static(s, at(along_at_y(st.road_left + y, 0), 0, z + 3), sx * w, 20);
          facades += t > half + c.scene.sidewalk_width - 1e-6 && t < half + c.scene.sidewalk_width + 3 + 8;
        }
      EXPECT_GT(facades, 10) << "seed " << seed;
      for (const auto& o : s.objects) {
        if (o.cls != "Car") continue;
        ++cars;
        const bool on_axis = std::abs(sim::wrap_angle(o.box[6] - theta)) < 0.2 ||
                             std::abs(sim::wrap_angle(o.box[6] - theta + kPi)) < 0.2;
        if (on_axis) {
          ++crossing_cars;
          const double lateral = (o.box[0] - x0) * w.x + o.box[1] * w.y;
          EXPECT_LT(std::abs(lateral), half) << "a car along the cross street off its road";
          // Driving on the right: up the axis on its +lateral side.
          EXPECT_EQ(lateral > 0, std::abs(sim::wrap_angle(o.box[6] - theta)) < 0.2);
          EXPECT_TRUE(o.box[1] > st.road_left || o.box[1] < st.road_right);
        }
      }
    }
    ASSERT_GT(cars, 30);
    EXPECT_GT(crossing_cars, cars / 5);
  }
  EXPECT_GE(oblique, 3);  // most of the six drawn angles are well off a right angle
  // No intersection unless a preset asks: the scene stays the straight street.
  std::mt19937_64 rng(1);
  EXPECT_TRUE(std::isnan(sim::generate_scene(preset("kitti_like"), rng).cross_street_x));
  EXPECT_EQ(sim::cut_interval(0, 10, 3, 4), (std::vector<std::array<double, 2>>{{0, 3}, {4, 10}}));
  EXPECT_EQ(sim::cut_interval(0, 10, -5, 4), (std::vector<std::array<double, 2>>{{4, 10}}));
  EXPECT_EQ(sim::cut_interval(0, 10, 12, 14), (std::vector<std::array<double, 2>>{{0, 10}}));
  EXPECT_TRUE(sim::cut_interval(0, 10, -1, 11).empty());
}

// The arc itself: the sensor's point and direction stay, the centre line keeps its length, and a
// lateral offset y lies at |R - y| from the centre of curvature (left and right bends).
TEST(SimRoadCurve, TheArcKeepsTheSensorLengthsAndOffsets) {
  for (const double r : {250.0, -400.0}) {
    const sim::RoadCurve c{r};
    const auto o = c.point(0, 0);
    EXPECT_NEAR(o[0], 0, 1e-12);
    EXPECT_NEAR(o[1], 0, 1e-12);
    EXPECT_NEAR(c.point(0, 3)[1], 3, 1e-12);
    double length = 0;
    for (int k = 0; k < 1000; ++k) {
      const auto a = c.point(k * 0.08, 0), b = c.point((k + 1) * 0.08, 0);
      length += std::hypot(b[0] - a[0], b[1] - a[1]);
    }
    EXPECT_NEAR(length, 80, 1e-3) << r;
    for (const double y : {-4.0, 6.5}) {
      const auto p = c.point(37, y);
      EXPECT_NEAR(std::hypot(p[0], p[1] - r), std::abs(r - y), 1e-9) << r << " " << y;
    }
    EXPECT_NEAR(c.turn(r * 0.1), 0.1, 1e-12);
  }
}

// A bent street: its cars stay in its lanes and point along it, no two objects overlap, every
// object's parts stay inside its label box, and the road along the arc is open.
TEST(SimRoadCurve, ABentStreetKeepsItsLanesObjectsAndOpenRoad) {
  sim::DomainConfig c = preset("kitti_like_urban");
  c.scene.curve_prob = 1;
  c.scene.curve_radius = {150, 160};
  for (auto& cls : c.classes) cls.open_door_prob = 0;  // every part inside its box (doors: SimCarDoors)
  c.scene.intersection_prob = 0;
  const sim::Street st = sim::street_of(c.scene);
  int lane_cars = 0;
  bool left = false, right = false;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    std::mt19937_64 rng(seed);
    const sim::Scene s = sim::generate_scene(c, rng);
    const double r = s.curve_radius;
    ASSERT_GE(std::abs(r), 150);
    (r > 0 ? left : right) = true;
    for (const auto& o : s.objects) {
      const double y = r - std::copysign(std::hypot(o.box[0], o.box[1] - r), r);  // lateral offset on the arc
      if (o.cls != "Car") continue;
      EXPECT_GT(y, st.road_right - 0.5) << "seed " << seed;
      EXPECT_LT(y, st.road_left + 0.5) << "seed " << seed;
      // Along the street: the tangent there, either way.
      const double sg = r > 0 ? 1 : -1, tangent = std::atan2(sg * o.box[0], sg * (r - o.box[1]));
      const double d = std::remainder(o.box[6] - tangent, 3.14159265358979);
      EXPECT_LT(std::abs(d), 0.25) << "seed " << seed << " heading " << o.box[6] << " tangent " << tangent;
      ++lane_cars;
    }
    std::vector<double> flat;
    for (const auto& o : s.objects) flat.insert(flat.end(), o.box.begin(), o.box.end());
    const auto n = static_cast<int64_t>(s.objects.size());
    const at::Tensor boxes = at::tensor(flat, at::kDouble).reshape({n, 7});
    EXPECT_LE((ops::boxes_iou_bev(boxes, boxes) - at::eye(n, at::kDouble)).max().item<double>(), 1e-9) << seed;
    for (const auto& p : s.primitives) {
      if (p.owner < 0) continue;
      const auto& b = s.objects[static_cast<size_t>(p.owner)].box;
      const double dx = p.centre.x - b[0], dy = p.centre.y - b[1];
      EXPECT_LE(std::abs(std::cos(b[6]) * dx + std::sin(b[6]) * dy), b[3] / 2 + 1e-9);
      EXPECT_LE(std::abs(-std::sin(b[6]) * dx + std::cos(b[6]) * dy), b[4] / 2 + 1e-9);
    }
    const sim::RoadCurve curve{r};
    for (double x = -80; x <= 80; x += 4) {
      const auto p = curve.point(x, (st.road_left + st.road_right) / 2);
      EXPECT_LT(first_static(s, {p[0], p[1], c.sensor.ground_z + 30}, {0, 0, -1}, 40), 0)
          << "seed " << seed << ": something static on the road at " << x << " m";
    }
  }
  EXPECT_GT(lane_cars, 20);
  EXPECT_TRUE(left && right);
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(R"({"name": "t", "sensor": {"beam_blocks": [{"beams": 4, "top_deg": 0,
      "bottom_deg": -10}]}, "scene": {"curve_radius": [100, 300]}, "classes": {"Car": {"per_frame": 1,
      "length": {"mean": 4, "std": 0.1}, "width": {"mean": 2, "std": 0.1}, "height": {"mean": 1.5, "std": 0.1}}}})",
                                                        "t.json"),
                            "scene.curve_radius: expected [min, max] in m with 150 <= min");
}

// Facades stand as high as the preset's building_height range says: every built block's height is
// drawn inside it, and a frame of a street lined with 8-40 m blocks returns points far above any
// the default 4-20 m blocks can give (their tops at most 19 m above the ground).
TEST(SimFacades, BuildingsAreAsTallAsThePresetSays) {
  sim::SceneOptions s;
  s.building_gap_prob = 0;
  s.building_height = {30, 35};
  std::mt19937_64 rng(4);
  double lo = 1e9, hi = 0;
  for (int k = 0; k < 500; ++k) {
    const sim::FacadeBlock b = sim::draw_facade_block(s, rng);
    ASSERT_TRUE(b.built);
    lo = std::min(lo, b.height), hi = std::max(hi, b.height);
  }
  EXPECT_GE(lo, 30);
  EXPECT_LE(hi, 35);
  EXPECT_GT(hi - lo, 4);  // drawn over the range, not pinned to one end
  auto highest = [](const sim::DomainConfig& c) {
    const sim::SimFrame f = sim::simulate_frame(c, 3, 0);
    double z = -1e9;
    for (size_t p = 0; p < f.points.size(); ++p) z = std::max(z, double(f.points.xyzi[4 * p + 2]));
    return z - (c.sensor.ground_z + c.sensor.mount_height);
  };
  sim::DomainConfig tall = preset("argoverse2_like_urban"), low = tall;
  low.scene.building_height = {4, 20};
  EXPECT_GT(highest(tall), 20.0);
  EXPECT_LT(highest(low), 19.0);
}

}  // namespace stal3d::test
