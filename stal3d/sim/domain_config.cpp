#include "stal3d/sim/domain_config.h"

#include <c10/util/Exception.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "stal3d/common/crc32c.h"
#include "stal3d/io/json_reader.h"
#include "stal3d/io/layered_json.h"

namespace stal3d::sim {
namespace {

using io::JsonObject;

int integer(JsonObject& o, const char* key, int fallback, int lo, int hi) {
  return static_cast<int>(o.integer_in(key, fallback, lo, hi));
}
// A key that must be there, with its range.
double required(JsonObject& o, const char* key, double lo, double hi) {
  return o.number_in(key, o.require<double>(key), lo, hi);
}

// [[x, value], ...] with increasing x >= 0 and values in [lo, hi]; `where` names the field and `x`
// the variable ("range m", "beam index") in the errors.
PiecewiseLinear curve_from_points(const std::vector<std::vector<double>>& points, const std::string& where, double hi,
                                  const char* x, double lo = 0) {
  PiecewiseLinear c;
  for (const auto& pt : points) {
    TORCH_CHECK(pt.size() == 2 && pt[0] >= 0 && pt[1] >= lo && pt[1] <= hi, where, ": expected [", x,
                ", value in [", lo, ", ", hi, "]] pairs");
    TORCH_CHECK(c.points.empty() || pt[0] > c.points.back()[0], where, ": expected increasing ", x, " values");
    c.points.push_back({pt[0], pt[1]});
  }
  return c;
}

PiecewiseLinear read_curve(JsonObject& r, const char* key, double hi, const char* x = "range m", double lo = 0) {
  return curve_from_points(r.require<std::vector<std::vector<double>>>(key), r.where(key), hi, x, lo);
}

// One curve over the beam index per azimuth sector (SensorOptions::kBeamSectors).
std::vector<PiecewiseLinear> read_sector_curves(JsonObject& r, const char* key) {
  const auto sectors = r.require<std::vector<std::vector<std::vector<double>>>>(key);
  TORCH_CHECK(sectors.size() == SensorOptions::kBeamSectors, r.where(key), ": expected ", SensorOptions::kBeamSectors,
              " curves (one per 45 deg azimuth sector from -180 deg), got ", sectors.size());
  std::vector<PiecewiseLinear> out;
  for (size_t k = 0; k < sectors.size(); ++k)
    out.push_back(curve_from_points(sectors[k], r.where(key) + "[" + std::to_string(k) + "]", 1, "beam index"));
  return out;
}

void read_ray_drop(JsonObject r, RayDropOptions& o) {
  o.dark_below = r.number_in("dark_below", o.dark_below, 0, 1);
  o.dark_probability = r.number_in("dark_probability", o.dark_probability, 0, 1);
  o.dark_ground = r.get<bool>("dark_ground", o.dark_ground);
  if (r.has("range_curve")) o.range_curve = read_curve(r, "range_curve", 1);
  r.finish();
}

// An optional [min, max] pair inside [lo, hi] (min > lo instead when `min_above_lo`).
void read_interval(JsonObject& r, const char* key, double lo, double hi, bool min_above_lo, const char* unit,
                   std::array<double, 2>& out) {
  if (!r.has(key)) return;
  const auto v = r.require<std::vector<double>>(key);
  const bool min_ok = v.size() == 2 && (min_above_lo ? v[0] > lo : v[0] >= lo);
  TORCH_CHECK(min_ok && v[0] <= v[1] && v[1] <= hi, r.where(key), ": expected [min, max]", unit, " with ", lo,
              min_above_lo ? " < " : " <= ", "min <= max <= ", hi);
  out = {v[0], v[1]};
}

void read_sensor(JsonObject r, SensorOptions& s) {
  std::vector<JsonObject> blocks = r.objects("beam_blocks");
  TORCH_CHECK(!blocks.empty(), r.where("beam_blocks"), ": expected a non-empty array of {beams, top_deg, bottom_deg}");
  s.blocks.clear();
  for (JsonObject& b : blocks) {
    BeamBlock block;
    block.beams = static_cast<int>(b.integer_in("beams", b.require<int64_t>("beams"), 1, 512));
    block.top_deg = required(b, "top_deg", -90, 90);
    block.bottom_deg = required(b, "bottom_deg", -90, 90);
    b.finish();
    TORCH_CHECK(block.top_deg >= block.bottom_deg, b.path(), ": expected top_deg >= bottom_deg");
    s.blocks.push_back(block);
  }
  s.azimuth_steps = integer(r, "azimuth_steps", s.azimuth_steps, 16, 20000);
  s.mount_height = r.number_in("mount_height", s.mount_height, 0.1, 10);
  s.ground_z = r.number_in("ground_z", s.ground_z, -10, 10);
  s.min_range = r.number_in("min_range", s.min_range, 0, 10);
  s.max_range = r.number_in("max_range", s.max_range, 5, 500);
  s.range_noise = r.number_in("range_noise", s.range_noise, 0, 1);
  s.dropout = r.number_in("dropout", s.dropout, 0, 1);
  s.min_power = r.number_in("min_power", s.min_power, 0, 1);
  s.intensity_noise = r.number_in("intensity_noise", s.intensity_noise, 0, 1);
  s.incidence_weight = r.number_in("incidence_weight", s.incidence_weight, 0, 1);
  if (r.has("intensity_range")) s.intensity_range = read_curve(r, "intensity_range", 1);
  if (r.has("intensity_map")) s.intensity_map = read_curve(r, "intensity_map", 1, "intensity");
  if (r.has("beam_dropout")) s.beam_dropout = read_curve(r, "beam_dropout", 1, "beam index");
  // Negative: a head stacked below the one whose frame the points are in.
  if (r.has("beam_origin_height")) s.beam_origin_height = read_curve(r, "beam_origin_height", 1, "beam index", -1);
  if (r.has("beam_dropout_sectors")) s.beam_dropout_sectors = read_sector_curves(r, "beam_dropout_sectors");
  if (r.has("ray_drop")) read_ray_drop(r.object("ray_drop"), s.ray_drop);
  read_interval(r, "ego_speed", 0, 60, false, " in m/s", s.ego_speed);
  read_interval(r, "yaw_rate_deg", -90, 90, false, " in deg/s", s.yaw_rate_deg);
  s.sweep_period = r.number_in("sweep_period", s.sweep_period, 0.01, 1);
  // Above ~0.2 degrees a firing could leave the azimuth bin the caster culled it for.
  s.azimuth_jitter_deg = r.number_in("azimuth_jitter_deg", s.azimuth_jitter_deg, 0, 0.2);
  r.finish();
}

void read_clutter(JsonObject r, ClutterOptions& c) {
  c.hedges_per_100m = r.number_in("hedges_per_100m", c.hedges_per_100m, 0, 100);
  c.bushes_per_100m = r.number_in("bushes_per_100m", c.bushes_per_100m, 0, 100);
  c.volumetric_crowns = r.get<bool>("volumetric_crowns", c.volumetric_crowns);
  read_interval(r, "foliage_density", 0, 100, true, " extinction in 1/m", c.foliage_density);
  c.fences_per_100m = r.number_in("fences_per_100m", c.fences_per_100m, 0, 100);
  c.bins_per_100m = r.number_in("bins_per_100m", c.bins_per_100m, 0, 100);
  c.signs_per_100m = r.number_in("signs_per_100m", c.signs_per_100m, 0, 100);
  c.parked_bicycles_per_100m = r.number_in("parked_bicycles_per_100m", c.parked_bicycles_per_100m, 0, 100);
  c.parked_mopeds_per_100m = r.number_in("parked_mopeds_per_100m", c.parked_mopeds_per_100m, 0, 100);
  c.parked_kick_scooters_per_100m =
      r.number_in("parked_kick_scooters_per_100m", c.parked_kick_scooters_per_100m, 0, 100);
  c.window_fraction = r.number_in("window_fraction", c.window_fraction, 0, 1);
  c.door_fraction = r.number_in("door_fraction", c.door_fraction, 0, 1);
  c.verges_per_100m = r.number_in("verges_per_100m", c.verges_per_100m, 0, 100);
  r.finish();
}

void read_scene(JsonObject r, SceneOptions& s) {
  s.lanes = integer(r, "lanes", s.lanes, 1, 8);
  s.lane_width = r.number_in("lane_width", s.lane_width, 2, 6);
  s.ego_lane = r.number_in("ego_lane", s.ego_lane, 0, 7);
  s.kerb_height = r.number_in("kerb_height", s.kerb_height, 0, 0.5);
  s.sidewalk_width = r.number_in("sidewalk_width", s.sidewalk_width, 0.5, 10);
  s.building_gap_prob = r.number_in("building_gap_prob", s.building_gap_prob, 0, 1);
  s.building_setback = r.number_in("building_setback", s.building_setback, 0, 30);
  read_interval(r, "building_height", 2, 200, true, " in m", s.building_height);
  s.poles_per_100m = r.number_in("poles_per_100m", s.poles_per_100m, 0, 100);
  s.trees_per_100m = r.number_in("trees_per_100m", s.trees_per_100m, 0, 100);
  s.ground_slope = r.number_in("ground_slope", s.ground_slope, 0, 0.1);
  s.ground_roughness = r.number_in("ground_roughness", s.ground_roughness, 0, 0.2);
  s.extent = r.number_in("extent", s.extent, 10, 300);
  s.ground_patch = r.number_in("ground_patch", s.ground_patch, 0, 100);
  read_interval(r, "ground_reflectivity", 0, 1, false, "", s.ground_reflectivity);
  s.intersection_prob = r.number_in("intersection_prob", s.intersection_prob, 0, 1);
  s.cross_traffic_share = r.number_in("cross_traffic_share", s.cross_traffic_share, 0, 1);
  // Flatter than 30 degrees the corners reach beyond the placement margins of the scene.
  read_interval(r, "intersection_angle_deg", 30, 150, false, " in degrees", s.intersection_angle_deg);
  s.curve_prob = r.number_in("curve_prob", s.curve_prob, 0, 1);
  // Tighter than 150 m the lanes' inner side shrinks by more than the objects' placement margin.
  read_interval(r, "curve_radius", 150, 1e5, false, " in m", s.curve_radius);
  s.roundabout_prob = r.number_in("roundabout_prob", s.roundabout_prob, 0, 1);
  read_interval(r, "roundabout_island_radius", 2, 30, false, " in m", s.roundabout_island_radius);
  s.roundabout_traffic_share = r.number_in("roundabout_traffic_share", s.roundabout_traffic_share, 0, 1);
  if (r.has("clutter")) read_clutter(r.object("clutter"), s.clutter);
  r.finish();
  TORCH_CHECK(s.ego_lane < s.lanes, r.where("ego_lane"), ": expected < lanes");
}

SizeStats read_size(JsonObject r) {
  SizeStats s;
  s.mean = required(r, "mean", 0.05, 30);
  s.std = required(r, "std", 0, 10);
  r.finish();
  return s;
}

std::vector<std::pair<CarShape, double>> read_car_shapes(JsonObject& cls, const std::string& name) {
  TORCH_CHECK(name == "Car", cls.where("shapes"), ": body types are for Car only");
  JsonObject r = cls.object("shapes");
  std::vector<std::pair<CarShape, double>> shapes;
  double total = 0;
  for (const std::string& key : r.keys()) {
    const std::optional<CarShape> shape = car_shape_from_name(key);
    TORCH_CHECK(shape, r.where(key), ": unknown body type (expected one of ", car_shape_names(), ")");
    const double weight = required(r, key.c_str(), 0, 1000);
    shapes.emplace_back(*shape, weight);
    total += weight;
  }
  r.finish();
  TORCH_CHECK(total > 0, cls.where("shapes"), ": expected {body type: weight} with a positive total weight");
  return shapes;
}

void read_rain(JsonObject r, RainOptions& o) {
  o.extinction_a = r.number_in("extinction_a", o.extinction_a, 0, 1);
  o.extinction_b = r.number_in("extinction_b", o.extinction_b, 0, 2);
  o.scatter_s = r.number_in("scatter_s", o.scatter_s, 0, 1);
  o.scatter_b = r.number_in("scatter_b", o.scatter_b, 0, 2);
  o.scatter_mean_range = r.number_in("scatter_mean_range", o.scatter_mean_range, 0.1, 50);
  o.scatter_max_range = r.number_in("scatter_max_range", o.scatter_max_range, 0.5, 50);
  o.noise_k = r.number_in("noise_k", o.noise_k, 0, 1);
  o.noise_r0 = r.number_in("noise_r0", o.noise_r0, 1, 1000);
  r.finish();
}

void read_fog(JsonObject r, FogOptions& o) {
  o.backscatter_length = r.number_in("backscatter_length", o.backscatter_length, 0, 100);
  r.finish();
}

}  // namespace

double PiecewiseLinear::at(double x) const {
  const auto& c = points;
  if (x <= c.front()[0]) return c.front()[1];
  if (x >= c.back()[0]) return c.back()[1];
  size_t k = 1;
  while (c[k][0] < x) ++k;
  const double w = (x - c[k - 1][0]) / (c[k][0] - c[k - 1][0]);
  return c[k - 1][1] + w * (c[k][1] - c[k - 1][1]);
}

double ray_drop_probability(const RayDropOptions& o, double reflectivity, double range, bool ground) {
  double dark = 0;
  if (o.dark_below > 0 && reflectivity < o.dark_below && (o.dark_ground || !ground))
    dark = o.dark_probability * (1 - reflectivity / o.dark_below);
  const double far = o.range_curve.empty() ? 0.0 : o.range_curve.at(range);
  return 1 - (1 - dark) * (1 - far);
}

bool ClutterOptions::any() const {
  return hedges_per_100m > 0 || bushes_per_100m > 0 || volumetric_crowns || fences_per_100m > 0 ||
         bins_per_100m > 0 || signs_per_100m > 0 || parked_bicycles_per_100m > 0 || window_fraction > 0 ||
         verges_per_100m > 0 || parked_mopeds_per_100m > 0 || parked_kick_scooters_per_100m > 0 || door_fraction > 0;
}

int SensorOptions::sector_of(double azimuth_rad) {
  const int k = static_cast<int>(std::floor((azimuth_rad + 3.14159265358979323846) / (3.14159265358979323846 / 4)));
  return std::clamp(k, 0, kBeamSectors - 1);
}

std::vector<double> SensorOptions::elevations_deg() const {
  std::vector<double> e;
  for (const auto& b : blocks) {
    for (int i = 0; i < b.beams; ++i) {
      const double t = b.beams == 1 ? 0.0 : double(i) / (b.beams - 1);
      e.push_back(b.top_deg + t * (b.bottom_deg - b.top_deg));
    }
  }
  return e;
}

namespace {

nlohmann::json without_documentation(const nlohmann::json& j) {
  if (j.is_array()) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& v : j) out.push_back(without_documentation(v));
    return out;
  }
  if (!j.is_object()) return j;
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [k, v] : j.items())
    if (k.empty() || k[0] != '_') out[k] = without_documentation(v);
  return out;
}

std::string settings_digest(const nlohmann::json& j) {
  char hex[9];
  std::snprintf(hex, sizeof hex, "%08x", crc32c(without_documentation(j).dump()));
  return hex;
}

}  // namespace

DomainConfig parse_domain_config(const std::string& text, const std::string& file) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    TORCH_CHECK(false, file, ": invalid JSON: ", e.what());
  }
  // Inheritance is resolved from the preset's folder (load_domain_config): as text, a _base_ would
  // be skipped like a comment and the preset read without its base.
  TORCH_CHECK(!(j.is_object() && j.contains("_base_")), file,
              ": _base_ can only be resolved from a preset file (load_domain_config / --domain PATH), not from text");
  DomainConfig c;
  c.source_file = file;
  c.settings_digest = settings_digest(j);
  JsonObject r(j, file + ":");
  c.name = r.get<std::string>("name", c.name);
  TORCH_CHECK(!c.name.empty(), r.where("name"), ": expected a non-empty string");
  const std::string fov = r.get<std::string>("label_fov", "360");
  TORCH_CHECK(fov == "front_camera" || fov == "360", r.where("label_fov"),
              ": expected \"front_camera\" or \"360\", got \"", fov, "\"");
  c.label_fov = fov == "front_camera" ? LabelFov::FrontCamera : LabelFov::Full;
  c.label_range = r.number_in("label_range", c.label_range, 5, 500);
  c.val_fraction = r.number_in("val_fraction", c.val_fraction, 0, 1);
  c.image_width = integer(r, "image_width", c.image_width, 16, 10000);
  c.image_height = integer(r, "image_height", c.image_height, 16, 10000);
  read_sensor(r.object("sensor"), c.sensor);
  if (r.has("scene")) read_scene(r.object("scene"), c.scene);
  if (r.has("rain")) read_rain(r.object("rain"), c.rain);
  if (r.has("fog")) read_fog(r.object("fog"), c.fog);
  JsonObject classes = r.object("classes");
  TORCH_CHECK(!classes.keys().empty(), classes.path(), ": expected a non-empty object {class name: {...}}");
  for (const std::string& name : classes.keys()) {
    TORCH_CHECK(name == "Car" || name == "Pedestrian" || name == "Cyclist", classes.where(name),
                ": unknown class (expected Car, Pedestrian or Cyclist)");
    JsonObject cr = classes.object(name);
    ClassOptions co;
    co.name = name;
    co.per_frame = required(cr, "per_frame", 0, 200);
    co.length = read_size(cr.object("length"));
    co.width = read_size(cr.object("width"));
    co.height = read_size(cr.object("height"));
    if (cr.has("shapes")) co.shapes = read_car_shapes(cr, name);
    if (cr.has("open_door_prob")) {
      TORCH_CHECK(name == "Car", cr.where("open_door_prob"), ": open doors are for Car only");
      co.open_door_prob = cr.number_in("open_door_prob", 0, 0, 1);
    }
    read_interval(cr, "speed", 0, 60, false, " in m/s", co.speed);
    cr.finish();
    c.classes.push_back(co);
  }
  classes.finish();
  r.finish();
  return c;
}

DomainConfig load_domain_config(const std::string& path) {
  TORCH_CHECK(std::ifstream(path).good(), "cannot open domain preset '", path, "'");
  return parse_domain_config(io::load_layered_json(path).dump(), path);
}

}  // namespace stal3d::sim
