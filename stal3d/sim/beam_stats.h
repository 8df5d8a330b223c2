#pragma once
// Per-beam statistics of spinning-LiDAR frames, real or simulated (issue 24): how many returns each
// beam gives per revolution and at which elevation it looks, measured from the points. Beside a
// simulated preset of the same sensor they calibrate the preset's beam-dependent dropout
// (`sensor.beam_dropout`): a beam that looks at the ground returns on nearly every firing unless the
// sensor loses it, so the real beam's return fraction over the simulated one's is what the
// simulation misses on that beam.
//
// Beams are numbered by measured elevation, 0 the highest, as the simulator numbers them (a real
// file's ring ids follow the firing order, which is not the elevation order on every sensor).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stal3d/sim/domain_config.h"

namespace stal3d::sim {

struct BeamStats {
  int frames = 0;
  std::vector<long long> returns;       // per beam id as given (ring id or nearest configured beam); grows with the ids
  std::vector<double> elevation_sum;    // degrees, summed over the beam's returns
  std::vector<double> azimuth_gaps;     // per frame: the firing step measured from a beam's neighbours (deg)
  // Per beam id, the sums a cone fit needs over its returns off the vertical axis: count, sum of
  // v = 1 / rho, of u = z / rho, of v^2, u v and u^2 (rho the horizontal range). A laser at height
  // h above the origin looking at elevation e puts every return on u = tan e + h v, whatever
  // surface it meets and whatever its range error; empty in statistics written before the fit.
  std::vector<std::array<double, 6>> cone_sums;
  // Per beam id, its returns in each azimuth sector (SensorOptions::sector_of, seen from above the
  // sensor); empty in statistics written before them.
  std::vector<std::array<long long, SensorOptions::kBeamSectors>> sector_returns;
  bool empty() const { return frames == 0; }
  // The firing step: the median over frames of each frame's mean gap between a beam's neighbouring
  // returns, gaps of dropped firings (1.5 times the median gap and wider) left out. The mean, not
  // the median: real KITTI files space their firings unevenly (about one gap in ten is half the
  // usual 0.179 deg), and only the mean counts the firings such a beam makes per revolution.
  double azimuth_step_deg() const;
  double firings_per_revolution() const { return 360.0 / azimuth_step_deg(); }
  // Beams that returned anything, highest first: measured elevation (the mean seen from the
  // origin) and returns per firing, and where the returns' ranges spread enough for it the cone
  // fit: the laser's own elevation and origin height and the rms of the returns' elevation about
  // the cone (NaN without a fit).
  struct Beam {
    int id = 0;
    double elevation_deg = 0;
    double return_fraction = 0;
    long long returns = 0;
    double own_elevation_deg = 0, origin_height = 0, cone_rms_deg = 0;
    // Returns per firing in each azimuth sector (all 0 without sector counts).
    std::array<double, SensorOptions::kBeamSectors> sector_fraction{};
    bool has_cone() const;
  };
  std::vector<Beam> by_elevation() const;
};

// Adds one frame of n points (x, y, z in the sensor's frame, `stride` doubles apart) with each
// point's beam id in [0, 512).
void add_beam_frame(BeamStats& s, const double* xyz, std::int64_t n, std::int64_t stride, const std::vector<int>& beam);

// Beam ids for frames that carry none (simulated frames): the configured beam whose elevation is
// nearest to the point's, each seen from the beam's own laser origin (`origin_heights` per beam,
// metres above the sensor; empty = all at the sensor).
std::vector<int> beams_by_elevation(const double* xyz, std::int64_t n, std::int64_t stride,
                                    const std::vector<double>& elevations_deg,
                                    const std::vector<double>& origin_heights = {});

// Ring ids for files that store their points ring by ring in firing order but carry no ring
// column (KITTI's .bin files: laser after laser, each one revolution counter-clockwise from +x
// round to +x). The azimuth is unwrapped along the file (a step back by more than 30 deg is a
// laser's silent stretch carrying on forward, not a firing out of order) and ring k is its k-th
// revolution past +x; ids never step back, so firings out of order at the crossing cannot start
// a ring twice. A laser without a single return is not seen. The ids follow the storage order
// (ring 0 first), not the elevation.
std::vector<int> rings_from_scan_order(const double* xyz, std::int64_t n, std::int64_t stride);

nlohmann::json beam_stats_json(const BeamStats& s);
// Reads what beam_stats_json wrote; `where` names the file in errors.
BeamStats beam_stats_from_json(const nlohmann::json& j, const std::string& where);
std::string format_beam_stats(const BeamStats& s);

// The beam dropout that makes the simulated beams return as often as the real ones: beams matched
// by elevation rank (same count required; or by their cones, below), dropout 1 - real / simulated
// fraction, clamped to [0, 1). A beam above max_elevation_deg is not measured (its misses are sky,
// which differs between scenes) and gets 0, as does a beam the simulation already loses more often
// than the real sensor. Paired by rank, the simulated side's beam ids must follow its elevations
// (as simulated frames' nearest configured beams do): the curve is over the simulator's beam index.
// The same per azimuth sector, where both sides counted them: `sector_curves` is
// `sensor.beam_dropout_sectors` (a beam's loss placed where the real sensor loses it; the overall
// curve then stays out of the preset). A sector where the simulated beam never returned gets 0.
struct BeamDropoutFit {
  std::vector<double> real_fraction, sim_fraction, real_elevation_deg, sim_elevation_deg, dropout;
  std::vector<bool> measured;
  PiecewiseLinear curve;  // (beam index, dropout), every beam: `sensor.beam_dropout`
  std::vector<PiecewiseLinear> sector_curves;  // kBeamSectors curves, or empty
};
// `pair_by_cones`: beams paired by their cone fits (own elevation and origin height) instead of by
// elevation rank, for sensors whose heads sit at heights far apart (Argoverse 2's two VLP-32C):
// seen from the frame's origin their beams interleave in an order that depends on the ranges.
BeamDropoutFit fit_beam_dropout(const BeamStats& real, const BeamStats& sim, double max_elevation_deg,
                                bool pair_by_cones = false);
std::string format_beam_dropout(const BeamDropoutFit& f);
nlohmann::json beam_dropout_json(const BeamDropoutFit& f);

}  // namespace stal3d::sim
