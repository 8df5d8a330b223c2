#pragma once
// A simulated LiDAR domain (configs/domains/*.json) as validated, typed options: the sensor, the
// street scene, the object classes with their size statistics, and the rain model.

#include <array>
#include <string>
#include <utility>
#include <vector>

#include "stal3d/sim/car_shape.h"

namespace stal3d::sim {

struct BeamBlock {
  int beams = 0;
  double top_deg = 0;     // elevation of the first beam
  double bottom_deg = 0;  // elevation of the last beam (inclusive)
};

// A piecewise-linear function (of range, or of the beam index): (x, value) points, linear between
// them, flat outside; empty means "no effect" (the caller's neutral value).
struct PiecewiseLinear {
  std::vector<std::array<double, 2>> points;
  bool empty() const { return points.empty(); }
  double at(double x) const;
};

// Returns lost beyond the plain dropout (on top of it, independently): dark surfaces (the
// probability grows linearly from 0 at reflectivity `dark_below` to `dark_probability` at 0) and
// range (`range_curve`: the probability by range). `dark_ground` false spares the ground the dark
// loss: KITTI's HDL-64E answers every firing on its dark asphalt ahead within 10 m, where dark
// paint and glass still lose returns (results/sim_realism_sensors.md).
struct RayDropOptions {
  double dark_below = 0;
  double dark_probability = 0;
  bool dark_ground = true;
  PiecewiseLinear range_curve;
};
double ray_drop_probability(const RayDropOptions& o, double reflectivity, double range, bool ground = false);

struct SensorOptions {
  std::vector<BeamBlock> blocks;  // beams spread uniformly inside each block
  int azimuth_steps = 2000;       // firings per revolution
  double mount_height = 1.73;     // sensor above the ground (m)
  double ground_z = -1.73;        // ground height in the point frame (sensor at ground_z + mount)
  double min_range = 1.0;
  double max_range = 120.0;
  double range_noise = 0.02;      // sigma of the Gaussian range error (m)
  double dropout = 0.0;           // probability that a firing returns nothing
  double min_power = 2e-6;        // detection threshold on reflectivity * cos(incidence) / r^2
  double intensity_noise = 0.05;  // relative sigma of the intensity
  // Intensity ~ sqrt(reflectivity) * ((1 - w) + w cos(incidence)) * f(range): spinning LiDARs
  // report a compressed reflectivity that depends weakly on the incidence; f (default 1) is the
  // fall with range (the HDL-64E's KITTI intensities drop towards 0 beyond ~40 m).
  double incidence_weight = 0.3;
  PiecewiseLinear intensity_range;
  // A monotone transfer curve applied to every reported intensity last (intensity in [0, 1] ->
  // intensity): a real sensor's response, fitted with `stal3d intensity-map` so that the preset's
  // intensity histogram matches real frames'. Empty = none.
  PiecewiseLinear intensity_map;
  // Drop probability by beam index (0 = the highest beam), on top of the dropout: real spinning
  // LiDARs lose more returns on some beams than on others.
  PiecewiseLinear beam_dropout;
  // The same by beam and azimuth sector: kBeamSectors curves over the beam index, sector k for the
  // firings at azimuth [-180 + 45 k, -135 + 45 k) deg (sectors 3 and 4 look ahead), on top of
  // beam_dropout. A real car's own body hides its lowest beams ahead of and behind it, not all
  // round. Empty = none.
  static constexpr int kBeamSectors = 8;
  std::vector<PiecewiseLinear> beam_dropout_sectors;
  static int sector_of(double azimuth_rad);
  RayDropOptions ray_drop;
  // A sweep is not an instant: each frame draws the ego speed (m/s, straight ahead) from this
  // range, the head turns once per `sweep_period` (clockwise seen from above, as Velodyne heads
  // do), and the points are reported uncompensated in the frame of the forward-facing moment
  // (where the labels are). [0, 0] = a standing sensor.
  std::array<double, 2> ego_speed{0, 0};
  // The ego's turn rate (deg/s, counter-clockwise = a left turn), drawn per frame from this range:
  // the head's firings then sweep a turning frame along an arc. [0, 0] = straight ahead.
  std::array<double, 2> yaw_rate_deg{0, 0};
  double sweep_period = 0.1;  // s
  // Gaussian error of each firing's azimuth (degrees; the encoder's and the firing timing's).
  double azimuth_jitter_deg = 0;
  // Height of each laser's own origin above the sensor's (m), by beam index (0 = the highest): a
  // real head's lasers sit up to ~0.2 m above the point frame's origin (KITTI's HDL-64E: two
  // blocks, measured with `dataset-stats --rings-from-order`), so its points lie on cones from
  // those origins and a ring seen from the frame's origin looks higher the nearer its returns.
  // Each beam's elevation is then its own, seen from its origin. Empty = every laser at the origin.
  // Below the origin (negative) for a second head stacked under the first (Argoverse 2's two
  // VLP-32C): its beams then follow the first head's in the beam index, each head highest first.
  PiecewiseLinear beam_origin_height;
  double origin_height(int beam) const { return beam_origin_height.empty() ? 0.0 : beam_origin_height.at(beam); }
  bool turns() const { return yaw_rate_deg[0] != 0 || yaw_rate_deg[1] != 0; }
  bool moves() const { return ego_speed[1] > 0 || turns(); }
  // Elevations in degrees in the beam index's order: the blocks' beams one after the other (one
  // head's highest first).
  std::vector<double> elevations_deg() const;
};

// Street furniture and vegetation beyond facades, poles and trees; counts are Poisson means per
// 100 m of street (both sides together). All off by default: a preset asks for its clutter.
struct ClutterOptions {
  double hedges_per_100m = 0;   // scattering volumes along the back of the sidewalks
  double bushes_per_100m = 0;   // scattering ellipsoids on the sidewalks' back half
  bool volumetric_crowns = false;  // tree crowns scatter instead of being solid ellipsoids
  std::array<double, 2> foliage_density{1.5, 4.0};  // extinction range of the volumes (1/m)
  double fences_per_100m = 0;   // railing runs: posts every ~2 m and two rails
  double bins_per_100m = 0;
  double signs_per_100m = 0;    // a pole with a retro-reflective plate facing the road
  double parked_bicycles_per_100m = 0;  // unlabelled (KITTI labels riders, not parked bicycles)
  // Parked motor scooters / mopeds and stand-up kick scooters, unlabelled like parked bicycles
  // (KITTI's Cyclist class is a rider on a bicycle; parked two-wheelers are background).
  double parked_mopeds_per_100m = 0;
  double parked_kick_scooters_per_100m = 0;
  double window_fraction = 0;   // share of facade bays with a dark glass pane
  // Share of the ground floor's bays with a door instead (wood, metal or glass, from the ground up).
  double door_fraction = 0;
  // Terrain behind the sidewalks: grass verges and embankments, low wide mounds rising from the
  // ground between the sidewalk and the facades (and in the gaps between them).
  double verges_per_100m = 0;
  bool any() const;
};

struct SceneOptions {
  int lanes = 2;
  double lane_width = 3.5;
  double ego_lane = 0;            // lane index of the sensor (0 = rightmost)
  double kerb_height = 0.15;
  double sidewalk_width = 3.0;
  double building_gap_prob = 0.25;  // chance that a facade segment is left open
  double building_setback = 1.0;    // extra distance of the facades behind the sidewalk
  std::array<double, 2> building_height{4, 20};  // facade heights, drawn per block (m)
  double poles_per_100m = 4;
  double trees_per_100m = 6;
  double ground_slope = 0.01;     // max |slope| of the ground plane
  double ground_roughness = 0.02; // amplitude of the ground height ripple (m)
  double extent = 90;             // scene half-length along the road (m)
  // Ground materials: square patches of this size (m) with a reflectivity drawn in the range
  // (patched asphalt, dark repairs, verges); 0 = one asphalt everywhere.
  double ground_patch = 0;
  std::array<double, 2> ground_reflectivity{0.03, 0.18};
  // Intersections: the chance that a frame has a cross street (same lanes and sidewalks, within
  // 60 % of the extent), the share of its cars that then drive on it, and the angle between the two
  // streets (degrees, drawn per intersection from this range; [90, 90] = right angles, no draw).
  double intersection_prob = 0;
  double cross_traffic_share = 0.3;
  std::array<double, 2> intersection_angle_deg{90, 90};
  // Curved streets: the chance that a frame's street bends, onto an arc of a radius drawn from
  // this range (m; either way), through the sensor.
  double curve_prob = 0;
  std::array<double, 2> curve_radius{200, 800};
  // Roundabouts: the chance that a frame without a cross street has one on the main street (ahead
  // or behind, roundabout.h), its central island's radius (m, drawn per roundabout; the ring road
  // is as wide as the street's lanes), and the share of the frame's cars that drive round it.
  double roundabout_prob = 0;
  std::array<double, 2> roundabout_island_radius{5, 10};
  double roundabout_traffic_share = 0.3;
  ClutterOptions clutter;
};

struct SizeStats {
  double mean = 0, std = 0;
};

struct ClassOptions {
  std::string name;             // KITTI type: Car, Pedestrian, Cyclist
  double per_frame = 0;         // Poisson mean of the objects placed in one frame
  SizeStats length, width, height;
  // Car only: body types with their relative weights, one drawn per car; empty = every car
  // classic (and no draw, so presets without a mix keep their scenes).
  std::vector<std::pair<CarShape, double>> shapes;
  // Car only: the chance that a parked car (at the kerb) has its front door open on one side, by
  // 25-65 degrees; the label box stays the body's, the door sticks out of it (annotation guides fit
  // the cuboid to the body). 0 = no door drawn (and no draw: the scenes stay as they were).
  double open_door_prob = 0;
  // Speed (m/s) along the heading of the class's objects on the roadway that are not parked (cars in
  // the lanes or on the cross street, cyclists at the kerb, pedestrians crossing), drawn per object:
  // a spinning sensor sees each such object where it is at the firing's moment, so the parts seen
  // away from the forward-facing moment (the labels' time) are shifted by speed x time. [0, 0] =
  // standing (and no draw: the scenes stay as they were).
  std::array<double, 2> speed{0, 0};
  bool travels() const { return speed[1] > 0; }
};

struct RainOptions {
  // Extinction alpha = a * R^b (1/m) for rain rate R in mm/h (a = 0.01, b = 0.6: the power law
  // of Goodin et al. 2019 that lidar rain models such as LISA build on).
  double extinction_a = 0.01, extinction_b = 0.6;
  // Chance that a firing is answered by droplets: p = s * R^b (capped at 0.5).
  double scatter_s = 0.004, scatter_b = 0.6;
  double scatter_mean_range = 3.0;  // droplet returns: exponential range distribution (m) ...
  double scatter_max_range = 10.0;  // ... truncated here
  // Extra range noise sigma = k * r * (1 - exp(-R / R0)).
  double noise_k = 0.002, noise_r0 = 50.0;
};

// Fog with meteorological visibility V (m): Koschmieder extinction alpha = 3.912 / V and droplet
// returns with probability min(0.5, backscatter_length * alpha), ranges as for rain.
struct FogOptions {
  double backscatter_length = 2.0;  // m
};

// The weather of one frame.
struct Weather {
  double rain_rate = 0;       // mm/h
  double fog_visibility = 0;  // m; 0 = no fog
};

enum class LabelFov { FrontCamera, Full };

struct DomainConfig {
  std::string name;
  std::string source_file;
  // CRC-32C of the preset's settings (its _base_ chain merged, '_' documentation keys left out), as
  // 8 hex digits: a dataset folder records it, so frames of an edited preset are not mixed in.
  std::string settings_digest;
  SensorOptions sensor;
  SceneOptions scene;
  std::vector<ClassOptions> classes;
  RainOptions rain;
  FogOptions fog;
  LabelFov label_fov = LabelFov::Full;
  double label_range = 80;  // objects beyond this (BEV distance) get no label
  double val_fraction = 0.5;
  int image_width = 1242, image_height = 375;
};

// Parses and validates a domain preset. Unknown keys, wrong types and out-of-range values throw,
// naming the file and the key (e.g. "kitti_like.json: sensor.azimuth_steps: expected an integer").
// Keys starting with '_' (e.g. "_sources") are documentation and ignored; "_base_" names presets
// this one is merged over (io/layered_json.h), so a variant states only what it changes.
DomainConfig load_domain_config(const std::string& path);
DomainConfig parse_domain_config(const std::string& json_text, const std::string& source_name);

}  // namespace stal3d::sim
