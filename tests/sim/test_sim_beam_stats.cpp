// Per-beam statistics and the beam-dropout fit (issue 24): returns per firing and elevations on a
// constructed sweep whose answer is known, the beam order by elevation whatever the ring ids, and
// the fit recovering a dropout the simulator was given, on simulated frames.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "sim_support.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/sim/beam_stats.h"
#include "stal3d/sim/dataset_stats.h"
#include "stal3d/sim/simulator.h"
#include "support.h"

namespace stal3d::test {
namespace {

constexpr double kPi = 3.14159265358979323846;

// One revolution of `firings` firings per beam at 10 m; beam k returns on firing a when keep(k, a).
template <typename Keep>
std::vector<double> sweep(const std::vector<double>& elevations_deg, int firings, Keep keep, std::vector<int>* ids,
                          const std::vector<int>& ring_of_beam) {
  std::vector<double> xyz;
  for (size_t k = 0; k < elevations_deg.size(); ++k) {
    const double e = elevations_deg[k] * kPi / 180;
    for (int a = 0; a < firings; ++a) {
      if (!keep(static_cast<int>(k), a)) continue;
      const double az = -kPi + (a + 0.5) * 2 * kPi / firings;
      xyz.insert(xyz.end(), {10 * std::cos(e) * std::cos(az), 10 * std::cos(e) * std::sin(az), 10 * std::sin(e)});
      ids->push_back(ring_of_beam[k]);
    }
  }
  return xyz;
}

// Per-beam statistics of `frames` simulated frames of a preset (seed 11), each point's beam the
// nearest configured one seen from its laser's origin, as `dataset-stats --beams-of` takes them.
sim::BeamStats simulated_beams(const sim::DomainConfig& c, int frames) {
  const std::vector<double> elevations = c.sensor.elevations_deg();
  std::vector<double> heights;
  if (!c.sensor.beam_origin_height.empty())
    for (size_t k = 0; k < elevations.size(); ++k) heights.push_back(c.sensor.origin_height(static_cast<int>(k)));
  const double sensor_z = c.sensor.ground_z + c.sensor.mount_height;
  sim::BeamStats s;
  for (int frame = 0; frame < frames; ++frame) {
    const sim::SimFrame f = sim::simulate_frame(c, 11, frame);
    std::vector<double> xyz;
    for (size_t p = 0; p < f.points.size(); ++p)
      xyz.insert(xyz.end(), {f.points.xyzi[4 * p], f.points.xyzi[4 * p + 1], f.points.xyzi[4 * p + 2] - sensor_z});
    const auto n = static_cast<std::int64_t>(f.points.size());
    sim::add_beam_frame(s, xyz.data(), n, 3, sim::beams_by_elevation(xyz.data(), n, 3, elevations, heights));
  }
  return s;
}

TEST(SimBeamStats, ReturnsPerFiringAndElevationsOfAKnownSweep) {
  // Four beams; the ring ids are not in elevation order (as in real files); beam 2 returns on
  // every other firing, beam 3 on three of four.
  const std::vector<double> elev{2, -5, -10, -15};
  const std::vector<int> ring_of_beam{2, 0, 3, 1};
  std::vector<int> ids;
  const auto xyz = sweep(elev, 1000, [](int k, int a) { return k == 2 ? a % 2 == 0 : k == 3 ? a % 4 != 0 : true; },
                         &ids, ring_of_beam);
  sim::BeamStats s;
  sim::add_beam_frame(s, xyz.data(), static_cast<std::int64_t>(ids.size()), 3, ids);
  EXPECT_NEAR(s.azimuth_step_deg(), 0.36, 1e-9);
  EXPECT_NEAR(s.firings_per_revolution(), 1000, 1e-6);
  const auto beams = s.by_elevation();
  ASSERT_EQ(beams.size(), 4u);
  const double fraction[4] = {1.0, 1.0, 0.5, 0.75};
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(beams[k].id, ring_of_beam[k]) << "rank " << k;
    EXPECT_NEAR(beams[k].elevation_deg, elev[k], 1e-9) << "rank " << k;
    EXPECT_NEAR(beams[k].return_fraction, fraction[k], 1e-9) << "rank " << k;
  }
  // A second frame keeps the fractions per firing (not per frame).
  sim::add_beam_frame(s, xyz.data(), static_cast<std::int64_t>(ids.size()), 3, ids);
  EXPECT_NEAR(s.by_elevation()[2].return_fraction, 0.5, 1e-9);

  // The same points without ring ids: the nearest configured elevation finds the beams.
  const std::vector<int> nearest =
      sim::beams_by_elevation(xyz.data(), static_cast<std::int64_t>(ids.size()), 3, {2.4, -4.6, -9.5, -15.3});
  for (size_t p = 0; p < ids.size(); ++p) ASSERT_EQ(ring_of_beam[nearest[p]], ids[p]) << "point " << p;

  STAL3D_EXPECT_THROWS_WITH(sim::add_beam_frame(s, xyz.data(), 2, 3, {0, -1}), "point 1 has beam id -1");
  EXPECT_EQ(s.frames, 2);  // the refused frame added nothing
  EXPECT_NEAR(s.by_elevation()[0].return_fraction, 1.0, 1e-9);
  STAL3D_EXPECT_THROWS_WITH(sim::add_beam_frame(s, xyz.data(), 2, 3, {0}), "1 beam ids for 2 points");
}

TEST(SimBeamStats, JsonRoundTripAndItsErrors) {
  std::vector<int> ids;
  const auto xyz = sweep({1, -8}, 500, [](int k, int a) { return k == 0 || a % 5 != 0; }, &ids, {0, 1});
  sim::BeamStats s;
  sim::add_beam_frame(s, xyz.data(), static_cast<std::int64_t>(ids.size()), 3, ids);
  const sim::BeamStats back = sim::beam_stats_from_json(sim::beam_stats_json(s), "stats.json");
  ASSERT_EQ(back.by_elevation().size(), 2u);
  EXPECT_NEAR(back.by_elevation()[1].return_fraction, 0.8, 1e-9);
  EXPECT_NEAR(back.azimuth_step_deg(), s.azimuth_step_deg(), 1e-12);
  nlohmann::json j = sim::beam_stats_json(s);
  j.erase("returns");
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "stats.json: beam statistics need 'returns'");
  j = sim::beam_stats_json(s);
  j["returns"] = {1};  // one beam's returns, two beams' elevations
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "one 'returns' and 'elevation_sum' entry");
  j = sim::beam_stats_json(s);
  j["azimuth_gaps"] = {0.0};
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "azimuth_gaps must be positive");
  // Counts are JSON integers: the fuzzer's "returns" entry 2999999999999999999999999999 (a number
  // beyond any integer, read as 3e27) was converted by a plain cast, undefined behaviour.
  j = nlohmann::json::parse(R"({"azimuth_gaps": [0.57], "elevation_sum": [11.4, 7], "frames": 1,
                                "returns": [2, 2999999999999999999999999999]})");
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"),
                            "stats.json: beam statistics: returns[1] must be a whole count");
  j["returns"] = {2, -1};
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "returns[1] must be a whole count");
  j["returns"] = {2, 3};
  j["frames"] = 1.5;
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "frames must be a whole count from 0 to");
  j["frames"] = 4294967296.0 * 4294967296.0;
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "frames must be a whole count");
  j["frames"] = 1;
  EXPECT_EQ(sim::beam_stats_from_json(j, "stats.json").returns, (std::vector<long long>{2, 3}));
}

// Lasers that sit above the origin: each beam's returns lie on its own cone, z = h + rho tan e,
// at ranges from 3 to 60 m with a range error along the ray. The fit recovers every laser's
// elevation and height; a beam that returned at one range only cannot tell them apart.
TEST(SimBeamStats, ConeFitRecoversEachLasersElevationAndOriginHeight) {
  const std::vector<double> elev{1.9, -3.5, -9.0, -20.0}, height{0.21, 0.20, 0.125, 0.0};
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> range(3, 60), turn(-kPi, kPi);
  std::normal_distribution<double> noise(0, 0.02);
  std::vector<double> xyz;
  std::vector<int> ids;
  for (size_t k = 0; k < elev.size(); ++k) {
    const double e = elev[k] * kPi / 180;
    for (int a = 0; a < 400; ++a) {
      const double r = range(rng) + noise(rng), az = turn(rng);
      xyz.insert(xyz.end(), {r * std::cos(e) * std::cos(az), r * std::cos(e) * std::sin(az), height[k] + r * std::sin(e)});
      ids.push_back(static_cast<int>(k));
    }
  }
  // Beam 4 returns at 12 m only.
  for (int a = 0; a < 50; ++a) {
    const double az = -kPi + a * 0.1;
    xyz.insert(xyz.end(), {12 * std::cos(az), 12 * std::sin(az), -1.0});
    ids.push_back(4);
  }
  const auto n = static_cast<std::int64_t>(ids.size());
  sim::BeamStats s;
  sim::add_beam_frame(s, xyz.data(), n, 3, ids);
  std::vector<sim::BeamStats::Beam> beams(5);
  ASSERT_EQ(s.by_elevation().size(), 5u);
  for (const auto& b : s.by_elevation()) beams[static_cast<size_t>(b.id)] = b;
  for (size_t k = 0; k < elev.size(); ++k) {
    const auto& b = beams[k];
    ASSERT_TRUE(b.has_cone()) << "beam " << k;
    EXPECT_NEAR(b.own_elevation_deg, elev[k], 1e-9) << "beam " << k;
    EXPECT_NEAR(b.origin_height, height[k], 1e-9) << "beam " << k;
    EXPECT_LT(b.cone_rms_deg, 1e-6) << "beam " << k;
    // Seen from the origin a raised laser looks higher than it is.
    if (height[k] > 0) {
      EXPECT_GT(b.elevation_deg, elev[k] + 0.1) << "beam " << k;
    }
  }
  EXPECT_FALSE(beams[4].has_cone());
  EXPECT_NE(sim::format_beam_stats(s).find("0.210"), std::string::npos) << sim::format_beam_stats(s);

  // The fit's sums travel in the JSON; statistics written before the fit still read, without it.
  const sim::BeamStats back = sim::beam_stats_from_json(sim::beam_stats_json(s), "stats.json");
  for (const auto& b : back.by_elevation()) {
    if (b.id == 2) {
      EXPECT_NEAR(b.origin_height, 0.125, 1e-9);
    }
  }
  EXPECT_NEAR(sim::beam_stats_json(s)["by_elevation"][1]["origin_height_m"].get<double>(), 0.20, 1e-9);
  nlohmann::json j = sim::beam_stats_json(s);
  j.erase("cone_sums");
  EXPECT_FALSE(sim::beam_stats_from_json(j, "old.json").by_elevation()[0].has_cone());
  j = sim::beam_stats_json(s);
  j["cone_sums"].erase(0);
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "4 'cone_sums' entries for 5 beams");
  j = sim::beam_stats_json(s);
  j["cone_sums"][1].push_back(0.0);
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "cone_sums[1] must hold 6 sums");
  j["cone_sums"][1].erase(6);
  j["cone_sums"][1].erase(0);
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "cone_sums[1] must hold 6 sums");

  // Told the lasers' heights, the nearest-elevation ids find every beam; from the origin alone the
  // near returns of the raised lasers land on a neighbour.
  const std::vector<double> elev5{1.9, -3.5, -9.0, -20.0, -4.76};
  const std::vector<int> told = sim::beams_by_elevation(xyz.data(), n - 50, 3, elev5, {0.21, 0.20, 0.125, 0.0, 0.0});
  const std::vector<int> blind = sim::beams_by_elevation(xyz.data(), n - 50, 3, elev5);
  int wrong_told = 0, wrong_blind = 0;
  for (std::int64_t p = 0; p < n - 50; ++p) {
    wrong_told += told[static_cast<size_t>(p)] != ids[static_cast<size_t>(p)];
    wrong_blind += blind[static_cast<size_t>(p)] != ids[static_cast<size_t>(p)];
  }
  EXPECT_EQ(wrong_told, 0);
  EXPECT_GT(wrong_blind, 5);
  STAL3D_EXPECT_THROWS_WITH(sim::beams_by_elevation(xyz.data(), 3, 3, elev5, {0.2}), "1 laser origin heights for 5 beams");
}

TEST(SimBeamStats, FitMeasuresGroundBeamsOnly) {
  const std::vector<double> elev{3, -4, -12};
  std::vector<int> ids_real, ids_sim;
  // Real: the top beam sees sky on 70 % of its firings, beam 1 loses a quarter, beam 2 a tenth.
  const auto real = sweep(
      elev, 1000, [](int k, int a) { return k == 0 ? a % 10 < 3 : k == 1 ? a % 4 != 0 : a % 10 != 0; }, &ids_real,
      {0, 1, 2});
  // Simulated: the top beam sees more sky, beam 2 already loses a fifth (more than the real one).
  const auto simulated =
      sweep(elev, 1000, [](int k, int a) { return k == 0 ? a % 10 < 2 : k == 2 ? a % 5 != 0 : true; }, &ids_sim,
            {0, 1, 2});
  sim::BeamStats r, m;
  sim::add_beam_frame(r, real.data(), static_cast<std::int64_t>(ids_real.size()), 3, ids_real);
  sim::add_beam_frame(m, simulated.data(), static_cast<std::int64_t>(ids_sim.size()), 3, ids_sim);
  const sim::BeamDropoutFit f = sim::fit_beam_dropout(r, m, -3);
  ASSERT_EQ(f.dropout.size(), 3u);
  EXPECT_FALSE(f.measured[0]);  // above the cut: sky, whatever the ratio says
  EXPECT_EQ(f.dropout[0], 0.0);
  EXPECT_TRUE(f.measured[1]);
  EXPECT_NEAR(f.dropout[1], 0.25, 1e-9);
  EXPECT_EQ(f.dropout[2], 0.0);  // the simulation loses more already: nothing to add
  ASSERT_EQ(f.curve.points.size(), 3u);
  for (int b = 0; b < 3; ++b) EXPECT_EQ(f.curve.points[b][0], b);
  EXPECT_NEAR(f.curve.at(1), 0.25, 1e-9);

  sim::BeamStats two;
  std::vector<int> ids2;
  const auto xyz2 = sweep({3, -4}, 1000, [](int, int) { return true; }, &ids2, {0, 1});
  sim::add_beam_frame(two, xyz2.data(), static_cast<std::int64_t>(ids2.size()), 3, ids2);
  STAL3D_EXPECT_THROWS_WITH(sim::fit_beam_dropout(r, two, -3), "the real frames have 3 beams with returns");
}

TEST(SimBeamStats, FitRecoversTheDropoutTheSimulatorWasGiven) {
  // Two simulations of the same scenes, one with a beam dropout: the fit of the first against the
  // second must find that dropout on the beams that look at the ground.
  sim::DomainConfig plain = preset("nuscenes_like"), dropping = plain;
  dropping.sensor.beam_dropout.points = {{8, 0.0}, {20, 0.4}, {31, 0.1}};
  const std::vector<double> elevations = plain.sensor.elevations_deg();
  const sim::BeamStats with = simulated_beams(dropping, 3), without = simulated_beams(plain, 3);
  EXPECT_NEAR(without.firings_per_revolution(), plain.sensor.azimuth_steps, 0.02 * plain.sensor.azimuth_steps);
  const sim::BeamDropoutFit fit = sim::fit_beam_dropout(with, without, -3);
  ASSERT_EQ(fit.dropout.size(), elevations.size());
  int measured = 0;
  for (size_t b = 0; b < fit.dropout.size(); ++b) {
    EXPECT_NEAR(fit.sim_elevation_deg[b], elevations[b], 0.2) << "beam " << b;
    if (!fit.measured[b]) continue;
    ++measured;
    const double p = dropping.sensor.beam_dropout.at(double(b));
    // Binomial noise over the beam's firings of three frames, and a few returns that move
    // between neighbouring beams with the range noise.
    const double n = 3 * fit.sim_fraction[b] * plain.sensor.azimuth_steps;
    EXPECT_NEAR(fit.dropout[b], p, 5 * std::sqrt(p * (1 - p) / n) + 0.02) << "beam " << b;
  }
  EXPECT_GE(measured, 20);  // HDL-32E-like: most beams look down
}

// Two stacked heads (argoverse2_like_urban): seen from the frame's origin their beams interleave, so
// pairing by rank is refused; paired by their cones the fit finds the dropout each head's beams
// were given, the lower head's at its own beam indices (32-63).
TEST(SimBeamStats, PairedByConesTheFitRecoversEachHeadsDropout) {
  sim::DomainConfig plain = preset("argoverse2_like_urban"), dropping = plain;
  dropping.sensor.beam_dropout.points = {{20, 0.0}, {26, 0.3}, {31, 0.0}, {57, 0.0}, {61, 0.5}, {63, 0.2}};
  const sim::BeamStats with = simulated_beams(dropping, 2), without = simulated_beams(plain, 2);
  STAL3D_EXPECT_THROWS_WITH(sim::fit_beam_dropout(with, without, -3), "pair the beams by their cones (--pair-by-cone)");
  const sim::BeamDropoutFit fit = sim::fit_beam_dropout(with, without, -3, true);
  ASSERT_EQ(fit.curve.points.size(), 64u);
  const std::vector<double> elevations = plain.sensor.elevations_deg();
  int measured = 0;
  for (size_t b = 0; b < 64; ++b) {
    ASSERT_EQ(fit.curve.points[b][0], double(b));  // rows in the simulator's beam order
    if (!fit.measured[b]) continue;
    ++measured;
    const double p = dropping.sensor.beam_dropout.at(double(b));
    const double n = 2 * fit.sim_fraction[b] * plain.sensor.azimuth_steps;
    EXPECT_NEAR(fit.dropout[b], p, 5 * std::sqrt(p * (1 - p) / n) + 0.02) << "beam " << b << " at " << elevations[b];
  }
  EXPECT_GE(measured, 16);  // both heads' beams at or below -3 deg
  // A side without a cone on every beam cannot be paired this way.
  sim::BeamStats no_cones = without;
  no_cones.cone_sums.clear();
  STAL3D_EXPECT_THROWS_WITH(sim::fit_beam_dropout(with, no_cones, -3, true), "of the simulated side has no cone fit");
}

// Returns by azimuth sector: a beam that returns everywhere but in one sector, half of it in
// another; the counts travel in the JSON.
TEST(SimBeamStats, ReturnsPerFiringBySector) {
  std::vector<int> ids;
  // 800 firings per revolution, 100 per 45-deg sector: firing a lies in sector a / 100.
  const auto xyz = sweep({-5, -10}, 800, [](int k, int a) { return k == 0 || (a / 100 != 4 && (a / 100 != 0 || a % 2)); },
                         &ids, {0, 1});
  sim::BeamStats s;
  sim::add_beam_frame(s, xyz.data(), static_cast<std::int64_t>(ids.size()), 3, ids);
  const auto beams = s.by_elevation();
  ASSERT_EQ(beams.size(), 2u);
  for (int k = 0; k < sim::SensorOptions::kBeamSectors; ++k) {
    EXPECT_NEAR(beams[0].sector_fraction[static_cast<size_t>(k)], 1.0, 1e-9) << "sector " << k;
    EXPECT_NEAR(beams[1].sector_fraction[static_cast<size_t>(k)], k == 4 ? 0.0 : k == 0 ? 0.5 : 1.0, 1e-9) << "sector " << k;
  }
  EXPECT_NEAR(beams[1].return_fraction, 6.5 / 8, 1e-9);
  const sim::BeamStats back = sim::beam_stats_from_json(sim::beam_stats_json(s), "stats.json");
  EXPECT_EQ(back.sector_returns, s.sector_returns);
  nlohmann::json j = sim::beam_stats_json(s);
  j["sector_returns"][1] = {1, 2, 3};
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "sector_returns[1] must hold 8 counts");
  j["sector_returns"][1] = {1, 2, 3, 4, 5, 6, 7, -8};
  STAL3D_EXPECT_THROWS_WITH(sim::beam_stats_from_json(j, "stats.json"), "sector_returns[1][7] must be a whole count");
  j.erase("sector_returns");
  EXPECT_TRUE(sim::beam_stats_from_json(j, "old.json").sector_returns.empty());
}

// The fit by sector finds a loss the simulator was given in two sectors only (ahead, behind).
TEST(SimBeamStats, SectorFitRecoversWhereTheSimulatorLosesReturns) {
  sim::DomainConfig plain = preset("nuscenes_like"), dropping = plain;
  dropping.sensor.beam_dropout_sectors.assign(sim::SensorOptions::kBeamSectors, {});
  dropping.sensor.beam_dropout_sectors[0].points = {{0, 0.5}};   // behind, -180 to -135 deg
  dropping.sensor.beam_dropout_sectors[4].points = {{8, 0.0}, {31, 0.6}};  // ahead-left, 0 to 45 deg
  const sim::BeamStats with = simulated_beams(dropping, 3), without = simulated_beams(plain, 3);
  const sim::BeamDropoutFit fit = sim::fit_beam_dropout(with, without, -3);
  ASSERT_EQ(fit.sector_curves.size(), static_cast<size_t>(sim::SensorOptions::kBeamSectors));
  int measured = 0;
  for (size_t b = 0; b < fit.dropout.size(); ++b) {
    if (!fit.measured[b]) continue;
    ++measured;
    for (int k = 0; k < sim::SensorOptions::kBeamSectors; ++k) {
      const auto& given = dropping.sensor.beam_dropout_sectors[static_cast<size_t>(k)];
      const double p = given.empty() ? 0.0 : given.at(double(b));
      // Binomial noise over a sector's firings of three frames (an eighth of the revolution).
      const double n = 3 * fit.sim_fraction[b] * plain.sensor.azimuth_steps / 8;
      EXPECT_NEAR(fit.sector_curves[static_cast<size_t>(k)].at(double(b)), p, 5 * std::sqrt(std::max(p, 0.02) / n) + 0.03)
          << "beam " << b << ", sector " << k;
    }
  }
  EXPECT_GE(measured, 20);
}

TEST(SimBeamStats, RingsFromTheScanOrderOfAFileStoredRingByRing) {
  // Eight lasers stored one after the other, each one revolution counter-clockwise from +x round to
  // +x (as KITTI's files hold them), 0.5 deg per firing, with the gaps real lasers have.
  std::vector<double> xyz;
  std::vector<int> truth;
  for (int ring = 0; ring < 8; ++ring) {
    std::vector<double> az;
    for (int a = 0; a < 720; ++a) {
      const double d = a * 0.5;  // turned from +x
      const bool keep = ring == 1   ? d >= 25                // sky first
                        : ring == 2 ? d < 100 || d > 260     // nothing behind
                        : ring == 3 ? d < 40 || d > 320      // returns only ahead
                        : ring == 6 ? d > 60 && d < 300      // nothing ahead
                                    : a % 7 != 3;            // dropped firings
      if (keep) az.push_back(d + 0.01);
    }
    if (ring == 0) az[0] = -0.3;  // the file's first firing a little before +x (jitter)
    // Firings out of order at the +x crossing and at the +-180 deg wrap.
    if (ring == 5) {
      std::swap(az[0], az[1]);
      std::swap(az[az.size() - 1], az[az.size() - 2]);
      for (size_t k = 1; k < az.size(); ++k)
        if (az[k - 1] < 180 && az[k] > 180) {
          std::swap(az[k - 1], az[k]);
          break;
        }
    }
    for (const double d : az) {
      const double r = d * kPi / 180;
      xyz.insert(xyz.end(), {10 * std::cos(r), 10 * std::sin(r), -1.0 - ring});
      truth.push_back(ring);
    }
  }
  const auto n = static_cast<std::int64_t>(truth.size());
  EXPECT_EQ(sim::rings_from_scan_order(xyz.data(), n, 3), truth);
}

TEST(SimBeamStats, RealKittiFilesHoldSixtyFourRingsInElevationOrder) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object/training/velodyne");
  for (const char* id : {"000000", "000001", "000002"}) {
    const at::Tensor points =
        io::load_points_bin(real_data("kitti_object/training/velodyne/") + id + ".bin", 4).to(at::kDouble).contiguous();
    const at::Tensor xyz = points.slice(1, 0, 3).contiguous();
    const auto n = xyz.size(0);
    const std::vector<int> ring = sim::rings_from_scan_order(xyz.data_ptr<double>(), n, 3);
    ASSERT_EQ(ring.back(), 63) << id;  // the HDL-64E's 64 lasers
    sim::BeamStats s;
    sim::add_beam_frame(s, xyz.data_ptr<double>(), n, 3, ring);
    const auto beams = s.by_elevation();
    ASSERT_EQ(beams.size(), 64u) << id;
    // Independent of the order: lasers look between the datasheet's +2 and -24.8 deg (seen from
    // the sensor's origin, a laser's own offset in height bends that by up to a degree or two),
    // each lower than the one stored before it except where the two blocks' lasers interleave.
    EXPECT_GT(beams.front().elevation_deg, 0) << id;
    EXPECT_LT(beams.back().elevation_deg, -20) << id;
    int in_order = 0;
    for (size_t k = 1; k < beams.size(); ++k) in_order += beams[k].id > beams[k - 1].id;
    EXPECT_GE(in_order, 56) << id;
    // The firing step counts the firings a laser makes per revolution although KITTI spaces them
    // unevenly: no laser returns more often than it fires, and the ones that look at the near
    // ground return on nearly every firing.
    double best = 0;
    for (const auto& b : beams) best = std::max(best, b.return_fraction);
    EXPECT_LE(best, 1.01) << id;
    EXPECT_GE(best, 0.95) << id;
  }
}

// KITTI's points lie on one cone per laser from a point above the frame's origin (the HDL-64E's
// lasers sit in two blocks above its base), and kitti_like_urban casts from those points at those
// lasers' own elevations: each configured beam within 0.01 deg and 3 mm of the real ring of the
// same rank, fitted on the three real frames. kitti_like's datasheet table from one origin is not
// this sensor's geometry.
TEST(SimBeamStats, TheKittiUrbanPresetCastsFromTheRealLasersOrigins) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object/training/velodyne");
  sim::BeamSource rings;
  rings.rings_from_order = true;
  const auto real = sim::compute_dataset_stats(real_data("kitti_object"), rings).beams.by_elevation();
  ASSERT_EQ(real.size(), 64u);
  const sim::SensorOptions urban = preset("kitti_like_urban").sensor;
  const std::vector<double> configured = urban.elevations_deg();
  ASSERT_EQ(configured.size(), 64u);
  for (size_t k = 0; k < real.size(); ++k) {
    ASSERT_TRUE(real[k].has_cone()) << "ring " << k;
    EXPECT_LT(real[k].cone_rms_deg, 0.01) << "ring " << k << ": its points lie on one cone";
    EXPECT_NEAR(configured[k], real[k].own_elevation_deg, 0.01) << "beam " << k;
    EXPECT_NEAR(urban.origin_height(static_cast<int>(k)), real[k].origin_height, 0.003) << "beam " << k;
  }
  const sim::SensorOptions datasheet = preset("kitti_like").sensor;
  for (size_t k = 0; k < real.size(); ++k) EXPECT_GT(real[k].origin_height - datasheet.origin_height(static_cast<int>(k)), 0.1);
}

// The preset whose beam table was measured on a real frame looks where that frame's rings look:
// each configured beam within 0.15 deg of the real ring of the same rank (SUSTechPOINTS' 40-beam
// frame). The other calibrated presets take their datasheets' tables: nuscenes_like_urban's low
// rings differ from the means measured on the nuScenes frame by up to 0.5 deg, kitti_like_urban's by
// about 1 deg (results/sim_realism_sensors.md says why).
TEST(SimBeamStats, TheSustechPresetLooksWhereTheRealSensorLooks) {
  STAL3D_REQUIRE_REAL_DATA("sustechpoints_example");
  sim::LidarFrameLayout layout;
  layout.features = 5;
  sim::BeamSource rings;
  rings.ring_column = 4;
  const sim::DatasetStats real = sim::compute_frame_stats(
      "sustech",
      {{real_data("sustechpoints_example/derived/velodyne/000965.bin"),
        real_data("sustechpoints_example/derived/label_lidar/000965.txt")}},
      layout, rings);
  const auto measured = real.beams.by_elevation();
  const std::vector<double> configured = preset("sustech_like_urban").sensor.elevations_deg();
  ASSERT_EQ(measured.size(), configured.size());
  for (size_t k = 0; k < configured.size(); ++k)
    EXPECT_NEAR(configured[k], measured[k].elevation_deg, 0.15) << "beam " << k;
  // lyft_like's assumed even table is not this sensor's: it misses by degrees.
  const std::vector<double> assumed = preset("lyft_like").sensor.elevations_deg();
  double worst = 0;
  for (size_t k = 0; k < assumed.size(); ++k) worst = std::max(worst, std::abs(assumed[k] - measured[k].elevation_deg));
  EXPECT_GT(worst, 2.0);
}

// Argoverse 2 stacks two VLP-32C, the lower one upside down: the real sweep's lasers 0-31 look at
// the datasheet table from the upper head's origin, lasers 32-63 at the same table turned over from
// 0.11 m below it. argoverse2_like_urban configures the heads one after the other (beams 0-31 and
// 32-63, each highest first) with those elevations and origins. Its ring ids come from the sweep's
// laser_number column, kept beside the real frame's derived points (tests/real_derived/README.md).
TEST(SimBeamStats, TheArgoverse2PresetLooksWhereTheRealSensorLooks) {
  STAL3D_REQUIRE_REAL_DATA("argoverse2_sensor");
  const std::string sweep = "argoverse2_sensor/adcf7d18-0510-35b0-a2fa-b4cea13a6d76/derived/";
  sim::LidarFrameLayout layout;
  layout.sensor_origin = {1.35, 0, 1.64};  // the upper head in the ego frame (the folder's README.md)
  sim::BeamSource rings;
  rings.ring_files = true;
  const sim::DatasetStats real = sim::compute_frame_stats(
      "av2",
      {{real_data(sweep + "velodyne/315973157959879000.bin"), real_data(sweep + "label_ego/315973157959879000.txt"),
        std::string(STAL3D_SOURCE_DIR) + "/tests/real_derived/argoverse2_315973157959879000.rings.u8"}},
      layout, rings);
  std::vector<sim::BeamStats::Beam> up, down;
  for (const auto& b : real.beams.by_elevation()) (b.id < 32 ? up : down).push_back(b);
  ASSERT_EQ(up.size(), 32u);
  ASSERT_EQ(down.size(), 32u);
  const auto higher = [](const auto& a, const auto& b) { return a.own_elevation_deg > b.own_elevation_deg; };
  for (auto* head : {&up, &down}) std::sort(head->begin(), head->end(), higher);
  const sim::SensorOptions av2 = preset("argoverse2_like_urban").sensor;
  const std::vector<double> configured = av2.elevations_deg();
  ASSERT_EQ(configured.size(), 64u);
  for (size_t k = 0; k < 32; ++k) {
    ASSERT_TRUE(up[k].has_cone() && down[k].has_cone()) << "beam " << k;
    EXPECT_NEAR(configured[k], up[k].own_elevation_deg, 0.05) << "upper head, beam " << k;
    EXPECT_NEAR(av2.origin_height(static_cast<int>(k)), 0.0, 1e-12);
    EXPECT_NEAR(up[k].origin_height, 0.0, 0.01) << "upper head, beam " << k;
    // The lower head's two lowest beams meet the ground within 12 m only, where the fit trades
    // elevation against origin height (-10.40 / -15.19 deg at -0.103 / -0.090 m).
    EXPECT_NEAR(configured[32 + k], down[k].own_elevation_deg, k >= 30 ? 0.2 : 0.05) << "lower head, beam " << k;
    EXPECT_NEAR(av2.origin_height(static_cast<int>(32 + k)), -0.11, 1e-12);
    EXPECT_NEAR(down[k].origin_height, -0.11, 0.025) << "lower head, beam " << k;
  }
  // The lower head is the upper one turned over, not a copy: the upper head's table misses it by
  // degrees, and its highest beam looks 10 deg above the upper head's.
  double worst = 0;
  for (size_t k = 0; k < 32; ++k) worst = std::max(worst, std::abs(configured[k] - down[k].own_elevation_deg));
  EXPECT_GT(worst, 5.0);
  EXPECT_GT(down[0].own_elevation_deg, up[0].own_elevation_deg + 9.0);
}

// Simulated argoverse2_like_urban frames come from both heads: each beam's returns lie on its cone
// from its own origin, the lower head's 0.11 m below the frame's (a negative origin height), and
// seen from the frame's origin the lower head's beams look lower than they are.
TEST(SimBeamStats, TheArgoverse2PresetCastsFromTwoStackedHeads) {
  const sim::DomainConfig c = preset("argoverse2_like_urban");
  const std::vector<double> elevations = c.sensor.elevations_deg();
  const sim::BeamStats s = simulated_beams(c, 1);
  int fitted = 0;
  for (const auto& b : s.by_elevation()) {
    if (!b.has_cone() || b.returns < 200) continue;
    ++fitted;
    const double h = c.sensor.origin_height(b.id);
    EXPECT_NEAR(b.origin_height, h, 0.01) << "beam " << b.id;
    EXPECT_NEAR(b.own_elevation_deg, elevations[static_cast<size_t>(b.id)], 0.02) << "beam " << b.id;
    if (h < 0) {
      EXPECT_LT(b.elevation_deg, b.own_elevation_deg - 0.1) << "beam " << b.id;
    }
  }
  EXPECT_GT(fitted, 56);
}

}  // namespace
}  // namespace stal3d::test
