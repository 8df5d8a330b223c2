// Roundabouts: the cut of the street's shapes at the disc against its chord, cars driving round the
// island, and the island, ring road and ring sidewalk seen by vertical rays.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sim_support.h"
#include "stal3d/sim/roundabout.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/street_layout.h"
#include "support.h"

namespace stal3d::test {
namespace {

constexpr double kPi = 3.14159265358979323846;

sim::DomainConfig with_roundabouts(double traffic_share) {
  sim::DomainConfig c = preset("kitti_like_urban");
  c.scene.roundabout_prob = 1;
  c.scene.roundabout_traffic_share = traffic_share;
  c.scene.intersection_prob = 0;
  c.scene.curve_prob = 0;  // the checks are in the straight street's coordinates
  for (auto& cls : c.classes) cls.open_door_prob = 0;
  return c;
}

}  // namespace

// A box along the street's axes is cut where the disc's chord over its band ends; a box beside the
// disc, a shape away from it and an object's part inside it are kept; a shape reaching in goes.
TEST(SimRoundabout, TheStreetIsCutAtTheDiscsChord) {
  const sim::Roundabout r{0, 0, 4, 4, 2};  // clear radius 10
  std::vector<sim::Primitive> prims = {
      sim::make_box({0, 5, 0}, {20, 1, 0.25}, 0, 0.25f, -1),     // band y in [4, 6]: chord sqrt(100 - 16)
      sim::make_box({0, 12, 0}, {20, 1, 0.25}, 0, 0.25f, -1),    // band [11, 13]: beyond the disc
      sim::make_cylinder({10.2, 0, 0}, 0.3, 1, 0.4f, -1),         // reaches 0.1 m into the disc
      sim::make_cylinder({10.5, 0.5, 0}, 0.1, 1, 0.4f, -1),       // 10.51 - 0.1 from the centre: outside
      sim::make_box({1, 1, 0}, {2, 1, 0.7}, 0, 0.3f, 3),          // an object's part
  };
  sim::clear_roundabout(r, prims, 0);
  ASSERT_EQ(prims.size(), 5u);
  const double chord = std::sqrt(84.0);
  EXPECT_NEAR(prims[0].centre.x - prims[0].half.x, -20, 1e-12);
  EXPECT_NEAR(prims[0].centre.x + prims[0].half.x, -chord, 1e-12);
  EXPECT_NEAR(prims[1].centre.x - prims[1].half.x, chord, 1e-12);
  EXPECT_NEAR(prims[1].centre.x + prims[1].half.x, 20, 1e-12);
  EXPECT_EQ(prims[0].centre.y, 5);
  EXPECT_EQ(prims[0].half.y, 1);
  EXPECT_EQ(prims[2].centre.y, 12);
  EXPECT_EQ(prims[2].half.x, 20);
  EXPECT_EQ(prims[3].centre.y, 0.5) << "the thin pole outside stays, the thick one goes";
  EXPECT_EQ(prims[4].owner, 3);
  // Only from `from` on.
  std::vector<sim::Primitive> early = {sim::make_cylinder({0, 0, 0}, 1, 1, 0.4f, -1)};
  sim::clear_roundabout(r, early, 1);
  EXPECT_EQ(early.size(), 1u);
}

// A footprint is forgotten when any part of it reaches into the disc, turned or not.
TEST(SimRoundabout, ClearingTheDiscForgetsTheFootprintsReachingIntoIt) {
  sim::Occupancy occ;
  occ.add({13, 0, 0, 4, 2, 1, 0});             // its near end 11 m from the centre: outside a 10 m disc
  occ.add({0, 11.5, 0, 4, 2, 1, 0});           // its near side 10.5 m away: outside
  occ.add({7, 7, 0, 4, 2, 1, kPi / 4});         // turned: its near end 9.9 - 2 = 7.9 m away: inside
  occ.add({-10.5, 0, 0, 2, 2, 1, 0});          // 9.5 m: inside
  occ.clear_disc(0, 0, 10);
  EXPECT_FALSE(occ.free({13, 0, 0, 1, 1, 1, 0}, 0));
  EXPECT_FALSE(occ.free({0, 11.5, 0, 1, 1, 1, 0}, 0));
  EXPECT_TRUE(occ.free({7, 7, 0, 1, 1, 1, 0}, 0));
  EXPECT_TRUE(occ.free({-10.5, 0, 0, 1, 1, 1, 0}, 0));
}

// Cars on the ring are centred in it, at least 1.2 m from its edges, and point along it
// counter-clockwise; no other object stands in the disc; the scene records the roundabout.
TEST(SimRoundabout, RingCarsDriveRoundTheIslandCounterClockwise) {
  const sim::DomainConfig c = with_roundabouts(1.0);
  const sim::Street st = sim::street_of(c.scene);
  int ring_cars = 0, off_the_street = 0;
  bool ahead = false, behind = false;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    std::mt19937_64 rng(seed);
    const sim::Scene s = sim::generate_scene(c, rng);
    ASSERT_FALSE(std::isnan(s.roundabout_x)) << "seed " << seed;
    (s.roundabout_x > 0 ? ahead : behind) = true;
    const double island = s.roundabout_island, outer = s.roundabout_outer;
    EXPECT_GE(island, c.scene.roundabout_island_radius[0]);
    EXPECT_LE(island, c.scene.roundabout_island_radius[1]);
    EXPECT_NEAR(outer - island, st.road_left - st.road_right, 1e-12) << "the ring is as wide as the street";
    EXPECT_NEAR(s.roundabout_y, (st.road_left + st.road_right) / 2, 1e-12);
    EXPECT_GT(std::abs(s.roundabout_x), outer + st.walk_width + 7.9) << "the ego stands before the ring";
    for (const auto& o : s.objects) {
      const double dx = o.box[0] - s.roundabout_x, dy = o.box[1] - s.roundabout_y, d = std::hypot(dx, dy);
      if (o.cls != "Car") {
        EXPECT_GE(d, outer + st.walk_width) << "seed " << seed << ": a " << o.cls << " in the disc";
        continue;
      }
      EXPECT_GE(d, island + 1.2 - 1e-9) << "seed " << seed;
      EXPECT_LE(d, outer - 1.2 + 1e-9) << "seed " << seed;
      // The heading's component across the radius, counter-clockwise: sin of the angle between.
      const double across = (dx * std::sin(o.box[6]) - dy * std::cos(o.box[6])) / d;
      EXPECT_GT(across, 0.98) << "seed " << seed << " at " << o.box[0] << ", " << o.box[1] << " heading " << o.box[6];
      ++ring_cars;
      // Round the whole ring, its sides too, not only where the straight street's lanes run through.
      off_the_street += std::abs(dy) > 0.7 * d;
    }
  }
  EXPECT_GT(ring_cars, 20);
  // About half of a uniform angle (|sin| > 0.7 on 49.4 % of the circle).
  EXPECT_GT(off_the_street, 0.3 * ring_cars) << "ring cars only where the straight street runs through";
  EXPECT_TRUE(ahead && behind);
}

// Seen from above: the island's kerbed top at kerb height out to its edge, nothing on the ring road,
// the ring's sidewalk all round except where the main road comes in, and the main street's
// sidewalks up to the ring's.
TEST(SimRoundabout, TheIslandRingAndSidewalksAreWhereTheyShouldBe) {
  sim::DomainConfig c = with_roundabouts(0.0);
  for (auto& cls : c.classes) cls.per_frame = 0;  // the static scene alone
  const sim::Street st = sim::street_of(c.scene);
  const double kerb = c.scene.kerb_height, road_half = (st.road_left - st.road_right) / 2;
  int island_hits = 0, sidewalk_hits = 0, entries = 0, street_walk = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    std::mt19937_64 rng(seed);
    const sim::Scene s = sim::generate_scene(c, rng);
    ASSERT_FALSE(std::isnan(s.roundabout_x));
    const double xc = s.roundabout_x, yc = s.roundabout_y, island = s.roundabout_island, outer = s.roundabout_outer;
    const double mid = outer + st.walk_width / 2, top = 30;
    auto hit_z = [&](double x, double y) {
      const double t = first_static(s, {x, y, top}, {0, 0, -1}, 60);
      return t < 0 ? std::nan("") : top - t;
    };
    for (int k = 0; k < 72; ++k) {
      const double th = k * 2 * kPi / 72, cs = std::cos(th), sn = std::sin(th);
      // The island's rim, beyond the planted mound (at most 85 % of its radius) and the tree's crown.
      const double z_island = hit_z(xc + 0.95 * island * cs, yc + 0.95 * island * sn);
      EXPECT_NEAR(z_island, s.ground.height(xc, yc) + kerb, 1e-9) << "seed " << seed << " at " << th;
      island_hits += !std::isnan(z_island);
      for (const double f : {0.1, 0.5, 0.9}) {
        const double rad = island + 0.3 + f * (outer - island - 0.6);
        EXPECT_TRUE(std::isnan(hit_z(xc + rad * cs, yc + rad * sn)))
            << "seed " << seed << ": something static on the ring road at radius " << rad << ", angle " << th;
      }
      const double x = xc + mid * cs, y = yc + mid * sn, lateral = std::abs(mid * sn);
      const double z_walk = hit_z(x, y);
      // Pieces of up to 3 m are left out where any part of one would lie across the road.
      if (lateral - 3.0 * std::abs(cs) - st.walk_width / 2 * std::abs(sn) > road_half + 0.1) {
        // The slope moves the ground under a piece by at most its half-length x 1 %.
        EXPECT_NEAR(z_walk, s.ground.height(x, y) + kerb, 0.03) << "seed " << seed << " at " << th;
        sidewalk_hits += !std::isnan(z_walk);
      } else if (lateral < road_half - 0.5) {
        EXPECT_TRUE(std::isnan(z_walk)) << "seed " << seed << ": the ring's sidewalk across the main road at " << th;
        ++entries;
      }
    }
    // The main street's sidewalks: off the ring road, and cut where the disc's chord over their band
    // ends (beyond it they run on).
    for (const int side : {-1, 1}) {
      const double y = st.behind_kerb(side, st.walk_width / 2), dy = std::abs(y - yc);
      for (const double rad : {island + 0.5, (island + outer) / 2, outer - 0.5}) {
        if (rad < dy + 0.1) continue;
        for (const double sx : {-1.0, 1.0})
          EXPECT_TRUE(std::isnan(hit_z(xc + sx * std::sqrt(rad * rad - dy * dy), y)))
              << "seed " << seed << ": the street's sidewalk on the ring road";
      }
      const double near = dy - st.walk_width / 2, chord = std::sqrt(std::pow(outer + st.walk_width, 2) - near * near);
      for (const double sx : {-1.0, 1.0}) {
        const double x = xc + sx * (chord + 0.3), z = hit_z(x, y);
        // A pole, bin or tree may stand there instead.
        if (!std::isnan(z) && std::abs(z - (s.ground.height(x, y) + kerb)) < 0.06) ++street_walk;
      }
    }
  }
  EXPECT_EQ(island_hits, 6 * 72);
  EXPECT_GT(sidewalk_hits, 6 * 40);
  EXPECT_GT(entries, 6 * 4);
  EXPECT_GE(street_walk, 6 * 3) << "the street's sidewalks run up to the disc";
}

TEST(SimRoundabout, ThePresetKeysAreChecked) {
  const char* const head = R"({"name": "t", "sensor": {"beam_blocks": [{"beams": 4, "top_deg": 0, "bottom_deg": -10}]},
      "classes": {"Car": {"per_frame": 1, "length": {"mean": 4, "std": 0.1}, "width": {"mean": 2, "std": 0.1},
      "height": {"mean": 1.5, "std": 0.1}}}, "scene": )";
  const sim::DomainConfig c = sim::parse_domain_config(std::string(head) +
                                                       R"({"roundabout_prob": 0.2, "roundabout_island_radius": [3, 12],
                                                       "roundabout_traffic_share": 0.5}})", "t.json");
  EXPECT_EQ(c.scene.roundabout_prob, 0.2);
  EXPECT_EQ(c.scene.roundabout_island_radius[1], 12);
  EXPECT_EQ(c.scene.roundabout_traffic_share, 0.5);
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(std::string(head) + R"({"roundabout_island_radius": [1, 5]}})", "t.json"),
                            "scene.roundabout_island_radius: expected [min, max] in m with 2 <= min");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(std::string(head) + R"({"roundabout_prob": 1.5}})", "t.json"),
                            "roundabout_prob");
  // The opt-in preset: a roundabout in roundabout_prob of the frames without a cross street, never
  // beside one.
  const sim::DomainConfig with = preset("kitti_like_urban_roundabouts");
  EXPECT_EQ(with.scene.roundabout_island_radius[0], 6);
  int rounds = 0, plain = 0;
  for (std::uint64_t seed = 0; seed < 300; ++seed) {
    std::mt19937_64 rng(seed);
    const sim::Scene s = sim::generate_scene(with, rng);
    if (!std::isnan(s.cross_street_x)) {
      EXPECT_TRUE(std::isnan(s.roundabout_x)) << "seed " << seed << ": a roundabout beside a cross street";
      continue;
    }
    (std::isnan(s.roundabout_x) ? plain : rounds) += 1;
  }
  const double share = static_cast<double>(rounds) / (rounds + plain);
  EXPECT_NEAR(share, with.scene.roundabout_prob, 0.08) << rounds << " of " << rounds + plain;
  // The calibrated presets keep them off: their frames stay as they were.
  for (const char* name : {"kitti_like", "kitti_like_urban", "waymo_like", "nuscenes_like_urban", "argoverse2_like_urban"})
    EXPECT_EQ(preset(name).scene.roundabout_prob, 0) << name;
}

}  // namespace stal3d::test
