#include "stal3d/sim/beam_stats.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "stal3d/common/string_printf.h"

namespace stal3d::sim {
namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Least squares of u = tan e + h v over a beam's returns (BeamStats::cone_sums); NaN where the
// returns' inverse ranges do not spread (one range only cannot tell a height from an elevation).
void fit_cone(const std::array<double, 6>& s, BeamStats::Beam& b) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  b.own_elevation_deg = b.origin_height = b.cone_rms_deg = nan;
  const double n = s[0];
  if (n < 3) return;
  const double svv = s[3] - s[1] * s[1] / n, suv = s[4] - s[2] * s[1] / n, suu = s[5] - s[2] * s[2] / n;
  if (!(svv > 1e-12 * n)) return;
  const double h = suv / svv, tan_e = (s[2] - h * s[1]) / n;
  b.origin_height = h;
  b.own_elevation_deg = std::atan(tan_e) * kDeg;
  b.cone_rms_deg = std::sqrt(std::max(0.0, suu - h * suv) / n) * kDeg;
}

}  // namespace

double BeamStats::azimuth_step_deg() const {
  TORCH_CHECK(!azimuth_gaps.empty(), "beam statistics: no beam had two returns, so the firing step is unknown");
  return median(azimuth_gaps);
}

bool BeamStats::Beam::has_cone() const { return std::isfinite(origin_height); }

std::vector<BeamStats::Beam> BeamStats::by_elevation() const {
  std::vector<Beam> out;
  const double firings = frames > 0 ? frames * firings_per_revolution() : 0;
  for (size_t b = 0; b < returns.size(); ++b) {
    if (returns[b] == 0) continue;
    out.push_back({static_cast<int>(b), elevation_sum[b] / double(returns[b]), double(returns[b]) / firings,
                   returns[b]});
    fit_cone(b < cone_sums.size() ? cone_sums[b] : std::array<double, 6>{}, out.back());
    if (b < sector_returns.size())
      for (int k = 0; k < SensorOptions::kBeamSectors; ++k)
        out.back().sector_fraction[static_cast<size_t>(k)] =
            double(sector_returns[b][static_cast<size_t>(k)]) / (firings / SensorOptions::kBeamSectors);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Beam& a, const Beam& b) { return a.elevation_deg > b.elevation_deg; });
  return out;
}

void add_beam_frame(BeamStats& s, const double* xyz, std::int64_t n, std::int64_t stride, const std::vector<int>& beam) {
  TORCH_CHECK(static_cast<std::int64_t>(beam.size()) == n, "beam statistics: ", beam.size(), " beam ids for ", n,
              " points");
  constexpr int kMaxBeams = 512;
  // Checked before anything is added: a refused frame leaves the statistics as they were.
  for (std::int64_t k = 0; k < n; ++k) {
    const int b = beam[static_cast<size_t>(k)];
    TORCH_CHECK(b >= 0 && b < kMaxBeams, "beam statistics: point ", k, " has beam id ", b, ", expected 0-",
                kMaxBeams - 1);
  }
  std::vector<std::vector<double>> azimuths;
  for (std::int64_t k = 0; k < n; ++k) {
    const int b = beam[static_cast<size_t>(k)];
    if (static_cast<size_t>(b) >= s.returns.size()) {
      s.returns.resize(static_cast<size_t>(b) + 1, 0);
      s.elevation_sum.resize(static_cast<size_t>(b) + 1, 0.0);
    }
    if (static_cast<size_t>(b) >= s.cone_sums.size()) s.cone_sums.resize(static_cast<size_t>(b) + 1, {});
    if (static_cast<size_t>(b) >= s.sector_returns.size()) s.sector_returns.resize(static_cast<size_t>(b) + 1, {});
    if (static_cast<size_t>(b) >= azimuths.size()) azimuths.resize(static_cast<size_t>(b) + 1);
    const double* p = xyz + k * stride;
    s.returns[static_cast<size_t>(b)] += 1;
    const double rho = std::hypot(p[0], p[1]);
    s.elevation_sum[static_cast<size_t>(b)] += std::atan2(p[2], rho) * kDeg;
    if (rho > 1e-3) {
      const double v = 1 / rho, u = p[2] / rho;
      std::array<double, 6>& c = s.cone_sums[static_cast<size_t>(b)];
      c[0] += 1, c[1] += v, c[2] += u, c[3] += v * v, c[4] += u * v, c[5] += u * u;
    }
    const double az = std::atan2(p[1], p[0]);
    azimuths[static_cast<size_t>(b)].push_back(az * kDeg);
    s.sector_returns[static_cast<size_t>(b)][static_cast<size_t>(SensorOptions::sector_of(az))] += 1;
  }
  std::vector<double> gaps;
  for (auto& a : azimuths) {
    std::sort(a.begin(), a.end());
    // Zero gaps are second returns of one firing, not neighbouring firings.
    for (size_t k = 1; k < a.size(); ++k)
      if (a[k] - a[k - 1] > 1e-6) gaps.push_back(a[k] - a[k - 1]);
  }
  ++s.frames;
  if (!gaps.empty()) {
    const double widest = 1.5 * median(gaps);
    double sum = 0;
    int count = 0;
    for (const double g : gaps)
      if (g < widest) sum += g, ++count;
    s.azimuth_gaps.push_back(sum / count);
  }
}

std::vector<int> beams_by_elevation(const double* xyz, std::int64_t n, std::int64_t stride,
                                    const std::vector<double>& elevations_deg,
                                    const std::vector<double>& origin_heights) {
  TORCH_CHECK(!elevations_deg.empty(), "beam statistics: no configured beam elevations");
  TORCH_CHECK(origin_heights.empty() || origin_heights.size() == elevations_deg.size(), "beam statistics: ",
              origin_heights.size(), " laser origin heights for ", elevations_deg.size(), " beams");
  std::vector<int> out(static_cast<size_t>(n));
  for (std::int64_t k = 0; k < n; ++k) {
    const double* p = xyz + k * stride;
    const double rho = std::hypot(p[0], p[1]);
    auto miss = [&](size_t b) {
      const double z = origin_heights.empty() ? p[2] : p[2] - origin_heights[b];
      return std::abs(elevations_deg[b] - std::atan2(z, rho) * kDeg);
    };
    size_t best = 0;
    double best_miss = miss(0);
    for (size_t b = 1; b < elevations_deg.size(); ++b) {
      const double m = miss(b);
      if (m < best_miss) best = b, best_miss = m;
    }
    out[static_cast<size_t>(k)] = static_cast<int>(best);
  }
  return out;
}

std::vector<int> rings_from_scan_order(const double* xyz, std::int64_t n, std::int64_t stride) {
  std::vector<int> ring(static_cast<size_t>(n), 0);
  // Out-of-order firings step back by a fraction of a degree; a step back by more is the laser's
  // silent stretch (sky, the ego's shadow) continuing forward round the revolution.
  constexpr double kLargestBackStep = 30;
  // The azimuth turned since +x, unwrapped over the revolutions; ring k is the k-th revolution.
  double turned = 0, previous = 0;
  int id = 0;
  for (std::int64_t k = 0; k < n; ++k) {
    const double* p = xyz + k * stride;
    const double az = std::atan2(p[1], p[0]) * kDeg;
    if (k == 0) {
      turned = az < -1 ? az + 360 : az;  // a first firing just before +x is jitter of ring 0's start
    } else {
      double step = az - previous;
      step = std::remainder(step, 360.0);  // across the +-180 deg wrap, either way
      if (step < -kLargestBackStep) step += 360;
      turned += step;
    }
    previous = az;
    // Never back: a firing out of order at the crossing stays in the ring its neighbours reached.
    id = std::max(id, static_cast<int>(std::floor(turned / 360)));
    ring[static_cast<size_t>(k)] = id;
  }
  return ring;
}

nlohmann::json beam_stats_json(const BeamStats& s) {
  nlohmann::json j{{"frames", s.frames},
                   {"returns", s.returns},
                   {"elevation_sum", s.elevation_sum},
                   {"azimuth_gaps", s.azimuth_gaps},
                   {"cone_sums", s.cone_sums},
                   {"sector_returns", s.sector_returns}};
  if (s.azimuth_gaps.empty()) return j;
  j["azimuth_step_deg"] = s.azimuth_step_deg();
  nlohmann::json beams = nlohmann::json::array();
  for (const auto& b : s.by_elevation()) {
    beams.push_back({{"id", b.id}, {"elevation_deg", b.elevation_deg}, {"return_fraction", b.return_fraction}});
    if (b.has_cone()) {
      beams.back()["own_elevation_deg"] = b.own_elevation_deg;
      beams.back()["origin_height_m"] = b.origin_height;
      beams.back()["cone_rms_deg"] = b.cone_rms_deg;
    }
  }
  j["by_elevation"] = beams;
  return j;
}

BeamStats beam_stats_from_json(const nlohmann::json& j, const std::string& where) {
  auto field = [&](const char* key) -> const nlohmann::json& {
    TORCH_CHECK(j.is_object() && j.contains(key), where, ": beam statistics need '", key,
                "' (as `stal3d dataset-stats --json` writes them under \"beams\")");
    return j.at(key);
  };
  // Counts must be JSON integers: nlohmann converts a number with a fraction or an exponent by a
  // plain cast, which for one beyond the integer's range is undefined behaviour (found by fuzzing:
  // a "returns" entry of 3e27).
  auto count = [&](const nlohmann::json& v, const std::string& what, long long max) {
    const bool whole = v.is_number_unsigned() ? v.get<unsigned long long>() <= static_cast<unsigned long long>(max)
                                              : v.is_number_integer() && v.get<long long>() >= 0;
    TORCH_CHECK(whole, where, ": beam statistics: ", what, " must be a whole count from 0 to ", max, ", got ",
                v.dump());
    return v.get<long long>();
  };
  BeamStats s;
  try {
    s.frames = static_cast<int>(count(field("frames"), "frames", std::numeric_limits<int>::max()));
    const nlohmann::json& returns = field("returns");
    TORCH_CHECK(returns.is_array(), where, ": beam statistics: 'returns' must be an array of counts");
    for (size_t b = 0; b < returns.size(); ++b)
      s.returns.push_back(count(returns[b], "returns[" + std::to_string(b) + "]", std::numeric_limits<long long>::max()));
    s.elevation_sum = field("elevation_sum").get<std::vector<double>>();
    s.azimuth_gaps = field("azimuth_gaps").get<std::vector<double>>();
    if (j.contains("cone_sums")) {
      // Read entry by entry: nlohmann fills a std::array from a longer JSON array and drops the rest.
      const nlohmann::json& cones = j.at("cone_sums");
      TORCH_CHECK(cones.is_array(), where, ": beam statistics: 'cone_sums' must be an array");
      for (size_t b = 0; b < cones.size(); ++b) {
        TORCH_CHECK(cones[b].is_array() && cones[b].size() == 6, where, ": beam statistics: cone_sums[", b,
                    "] must hold 6 sums, got ", cones[b].dump());
        s.cone_sums.push_back(cones[b].get<std::array<double, 6>>());
      }
    }
    if (j.contains("sector_returns")) {
      const nlohmann::json& sectors = j.at("sector_returns");
      TORCH_CHECK(sectors.is_array(), where, ": beam statistics: 'sector_returns' must be an array");
      for (size_t b = 0; b < sectors.size(); ++b) {
        TORCH_CHECK(sectors[b].is_array() && sectors[b].size() == SensorOptions::kBeamSectors, where,
                    ": beam statistics: sector_returns[", b, "] must hold ", SensorOptions::kBeamSectors, " counts");
        std::array<long long, SensorOptions::kBeamSectors> row{};
        for (size_t k = 0; k < row.size(); ++k)
          row[k] = count(sectors[b][k], "sector_returns[" + std::to_string(b) + "][" + std::to_string(k) + "]",
                         std::numeric_limits<long long>::max());
        s.sector_returns.push_back(row);
      }
    }
  } catch (const nlohmann::json::exception& e) {
    TORCH_CHECK(false, where, ": beam statistics: ", e.what());
  }
  TORCH_CHECK(s.frames > 0 && !s.returns.empty() && s.returns.size() == s.elevation_sum.size() &&
                  !s.azimuth_gaps.empty(),
              where, ": beam statistics: expected frames > 0 and one 'returns' and 'elevation_sum' entry per beam");
  for (const double g : s.azimuth_gaps)
    TORCH_CHECK(std::isfinite(g) && g > 0, where, ": beam statistics: azimuth_gaps must be positive");
  TORCH_CHECK(s.cone_sums.empty() || s.cone_sums.size() == s.returns.size(), where, ": beam statistics: ",
              s.cone_sums.size(), " 'cone_sums' entries for ", s.returns.size(), " beams, expected one per beam");
  for (size_t b = 0; b < s.cone_sums.size(); ++b)
    for (const double v : s.cone_sums[b])
      TORCH_CHECK(std::isfinite(v), where, ": beam statistics: cone_sums[", b, "] must be finite numbers");
  TORCH_CHECK(s.sector_returns.empty() || s.sector_returns.size() == s.returns.size(), where, ": beam statistics: ",
              s.sector_returns.size(), " 'sector_returns' entries for ", s.returns.size(), " beams, expected one per beam");
  return s;
}

std::string format_beam_stats(const BeamStats& s) {
  if (s.empty() || s.azimuth_gaps.empty()) return "beams: no returns\n";
  const std::vector<BeamStats::Beam> beams = s.by_elevation();
  std::string out = string_printf("beams: %zu with returns, firing step %.3f deg (%.0f firings/revolution)\n",
                                  beams.size(), s.azimuth_step_deg(), s.firings_per_revolution());
  // The cone fit's columns: the laser's own elevation and origin height, and the rms of its
  // returns' elevation about that cone (near 0 when one laser's returns lie on one cone).
  out += "  beam   id  elevation  returns/frame  returns/firing  own elevation  origin dz  cone rms\n";
  int rank = 0;
  for (const auto& b : beams) {
    out += string_printf("  %4d %4d %9.2f  %13.0f  %14.3f", rank++, b.id, b.elevation_deg,
                         double(b.returns) / s.frames, b.return_fraction);
    out += b.has_cone() ? string_printf("  %13.2f  %9.3f  %8.4f\n", b.own_elevation_deg, b.origin_height, b.cone_rms_deg)
                        : std::string("              -          -         -\n");
  }
  return out;
}

namespace {

// Which simulated beam each real beam (both highest first as seen from the frame's origin) is
// paired with. By rank (one head: the simulator numbers its beams by elevation), or `by_cones`, as
// for two heads stacked at different heights whose beams interleave differently at different
// ranges: the simulated beam nearest in own elevation and origin height (0.1 m counting as 1 deg),
// one real beam to each.
std::vector<size_t> pair_beams(const std::vector<BeamStats::Beam>& r, const std::vector<BeamStats::Beam>& m,
                               bool by_cones) {
  std::vector<size_t> pair(r.size());
  if (!by_cones) {
    for (size_t k = 1; k < m.size(); ++k)
      TORCH_CHECK(m[k].id > m[k - 1].id, "beam dropout: the simulated side's beam ids do not follow the elevation (",
                  "beam ", m[k - 1].id, " at ", m[k - 1].elevation_deg, " deg above beam ", m[k].id, "): give the ",
                  "statistics of simulated frames taken with dataset-stats --beams-of; for a preset whose lasers sit ",
                  "at heights far apart (two stacked heads), pair the beams by their cones (--pair-by-cone)");
    for (size_t k = 0; k < r.size(); ++k) pair[k] = k;
    return pair;
  }
  for (const auto* side : {&r, &m})
    for (const BeamStats::Beam& b : *side)
      TORCH_CHECK(b.has_cone(), "beam dropout: pairing by cones, but beam ", b.id, " of the ",
                  side == &r ? "real" : "simulated", " side has no cone fit (its returns' ranges do not spread)");
  std::vector<int> taken(m.size(), -1);
  for (size_t i = 0; i < r.size(); ++i) {
    double best = 1e300;
    for (size_t j = 0; j < m.size(); ++j) {
      const double d = std::abs(r[i].own_elevation_deg - m[j].own_elevation_deg) +
                       10 * std::abs(r[i].origin_height - m[j].origin_height);
      if (d < best) best = d, pair[i] = j;
    }
    TORCH_CHECK(taken[pair[i]] < 0, "beam dropout: real beams ", r[static_cast<size_t>(taken[pair[i]])].id, " and ",
                r[i].id, " both lie nearest to simulated beam ", m[pair[i]].id,
                " by their cones: the two sides are not the same sensor");
    taken[pair[i]] = static_cast<int>(i);
  }
  return pair;
}

}  // namespace

BeamDropoutFit fit_beam_dropout(const BeamStats& real, const BeamStats& sim, double max_elevation_deg,
                                bool pair_by_cones) {
  const auto r = real.by_elevation(), m = sim.by_elevation();
  TORCH_CHECK(r.size() == m.size(), "beam dropout: the real frames have ", r.size(), " beams with returns, the ",
              "simulated ones ", m.size(), ": a fit needs the same sensor on both sides");
  const std::vector<size_t> pair = pair_beams(r, m, pair_by_cones);
  // The curve is over the simulator's beam index: rows in its order.
  std::vector<size_t> rows(r.size());
  for (size_t k = 0; k < rows.size(); ++k) rows[k] = k;
  std::sort(rows.begin(), rows.end(), [&](size_t a, size_t b) { return m[pair[a]].id < m[pair[b]].id; });
  BeamDropoutFit f;
  for (const size_t k : rows) {
    const BeamStats::Beam& s = m[pair[k]];
    const bool measured = r[k].elevation_deg <= max_elevation_deg && s.return_fraction > 0;
    const double p = measured ? std::clamp(1 - r[k].return_fraction / s.return_fraction, 0.0, 0.99) : 0.0;
    f.real_fraction.push_back(r[k].return_fraction);
    f.sim_fraction.push_back(s.return_fraction);
    f.real_elevation_deg.push_back(r[k].elevation_deg);
    f.sim_elevation_deg.push_back(s.elevation_deg);
    f.measured.push_back(measured);
    f.dropout.push_back(p);
    // The simulator's beam index: the configured beam these simulated returns came from.
    f.curve.points.push_back({double(s.id), p});
  }
  if (!real.sector_returns.empty() && !sim.sector_returns.empty()) {
    f.sector_curves.resize(SensorOptions::kBeamSectors);
    for (size_t sector = 0; sector < f.sector_curves.size(); ++sector) {
      for (size_t row = 0; row < rows.size(); ++row) {
        const size_t k = rows[row];
        const double real_f = r[k].sector_fraction[sector], sim_f = m[pair[k]].sector_fraction[sector];
        const bool measured = f.measured[row] && sim_f > 0;
        f.sector_curves[sector].points.push_back(
            {double(m[pair[k]].id), measured ? std::clamp(1 - real_f / sim_f, 0.0, 0.99) : 0.0});
      }
    }
  }
  return f;
}

std::string format_beam_dropout(const BeamDropoutFit& f) {
  std::string out = "  beam  real elev  sim elev  real ret/firing  sim ret/firing  dropout\n";
  for (size_t k = 0; k < f.dropout.size(); ++k)
    out += string_printf("  %4.0f %10.2f %9.2f %16.3f %15.3f  %s\n", f.curve.points[k][0], f.real_elevation_deg[k],
                         f.sim_elevation_deg[k], f.real_fraction[k], f.sim_fraction[k],
                         f.measured[k] ? string_printf("%.3f", f.dropout[k]).c_str() : "- (above the cut)");
  return out;
}

nlohmann::json beam_dropout_json(const BeamDropoutFit& f) {
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& p : f.curve.points) curve.push_back({p[0], p[1]});
  nlohmann::json sectors = nlohmann::json::array();
  for (const auto& c : f.sector_curves) {
    nlohmann::json one = nlohmann::json::array();
    for (const auto& p : c.points) one.push_back({p[0], p[1]});
    sectors.push_back(one);
  }
  return {{"beam_dropout", curve},
          {"beam_dropout_sectors", sectors},
          {"real_fraction", f.real_fraction},
          {"sim_fraction", f.sim_fraction},
          {"real_elevation_deg", f.real_elevation_deg},
          {"sim_elevation_deg", f.sim_elevation_deg},
          {"measured", f.measured}};
}

}  // namespace stal3d::sim
