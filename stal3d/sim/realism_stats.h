#pragma once
// The statistics that tell a simulated LiDAR frame from a real one, computed the same way on both
// (issue 24): ground-point density by range, the share of points that are neither ground nor inside
// a labelled box (background: walls, vegetation, furniture), and the intensity histogram. Only the
// front camera's view (|azimuth| <= 45 deg) counts, where KITTI-style datasets label every object.
//
// Ground points: the lowest point of each 2 m x 2 m BEV cell is the local ground (when it lies below
// max_ground_z in the sensor frame) and every point up to ground_band above it is ground.

#include <array>
#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

namespace stal3d::sim {

struct RealismOptions {
  std::vector<double> range_edges{0, 10, 20, 30, 40, 50, 60, 70};
  double half_fov_deg = 45;
  double cell = 2.0;
  double ground_band = 0.25;
  double max_ground_z = -1.0;
  int intensity_bins = 10;  // over [0, 1]
};

struct RealismStats {
  RealismOptions options;
  int frames = 0;
  long long points = 0, ground = 0, in_boxes = 0, background = 0;  // in the view
  std::vector<long long> ground_by_range;  // one per range bin (the last bin is [edges.back(), inf) and left out)
  std::vector<long long> intensity;        // counts per bin
  // Ground points per m^2 of the view's annulus sector, per frame, by range bin.
  std::vector<double> ground_density() const;
  double background_share() const { return points ? double(background) / points : 0; }
  double ground_share() const { return points ? double(ground) / points : 0; }
  std::vector<double> intensity_share() const;
};

RealismStats make_realism_stats(const RealismOptions& o = {});

// Adds one frame: `xyzi` holds n points (x, y, z, intensity), `boxes` the labelled boxes in the
// LiDAR frame (x, y, z centre, dx, dy, dz, heading).
void add_realism_frame(RealismStats& s, const float* xyzi, std::int64_t n,
                       const std::vector<std::array<double, 7>>& boxes);

nlohmann::json realism_json(const RealismStats& s);
std::string format_realism(const RealismStats& s);

}  // namespace stal3d::sim
