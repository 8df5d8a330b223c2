#include "stal3d/sim/domain_config.h"

#include <c10/util/Exception.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

namespace stal3d::sim {
namespace {

using nlohmann::json;

// Walks one JSON object: every key read is recorded so that leftovers (typos) can be reported.
class Reader {
 public:
  Reader(const json& j, std::string file, std::string prefix)
      : j_(j), file_(std::move(file)), prefix_(std::move(prefix)) {
    TORCH_CHECK(j_.is_object(), file_, ": ", where(""), "expected a JSON object");
  }

  void number(const char* key, double& out, double lo, double hi) {
    const json* v = find(key);
    if (!v) return;
    TORCH_CHECK(v->is_number(), file_, ": ", where(key), "expected a number, got ", v->type_name());
    const double d = v->get<double>();
    TORCH_CHECK(d >= lo && d <= hi, file_, ": ", where(key), "expected a value in [", lo, ", ", hi,
                "], got ", d);
    out = d;
  }
  void integer(const char* key, int& out, int lo, int hi) {
    const json* v = find(key);
    if (!v) return;
    TORCH_CHECK(v->is_number_integer(), file_, ": ", where(key), "expected an integer, got ",
                v->type_name());
    const long long d = v->get<long long>();
    TORCH_CHECK(d >= lo && d <= hi, file_, ": ", where(key), "expected an integer in [", lo, ", ",
                hi, "], got ", d);
    out = static_cast<int>(d);
  }
  void string(const char* key, std::string& out) {
    const json* v = find(key);
    if (!v) return;
    TORCH_CHECK(v->is_string(), file_, ": ", where(key), "expected a string, got ", v->type_name());
    out = v->get<std::string>();
  }
  const json* object(const char* key) {
    const json* v = find(key);
    if (v) TORCH_CHECK(v->is_object(), file_, ": ", where(key), "expected an object");
    return v;
  }
  const json* array(const char* key) {
    const json* v = find(key);
    if (v) TORCH_CHECK(v->is_array(), file_, ": ", where(key), "expected an array");
    return v;
  }
  const json* required(const char* key) {
    const json* v = find(key);
    TORCH_CHECK(v, file_, ": ", where(key), "missing required key");
    return v;
  }
  std::string path(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  const std::string& file() const { return file_; }

  // Call after reading: any key not consumed is an error (documentation keys start with '_').
  void finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (!it.key().empty() && it.key()[0] == '_') continue;
      TORCH_CHECK(seen_.count(it.key()), file_, ": ", where(it.key()), "unknown key");
    }
  }

 private:
  const json* find(const std::string& key) {
    seen_.insert(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  std::string where(const std::string& key) const {
    const std::string p = key.empty() ? prefix_ : path(key);
    return p.empty() ? "" : p + ": ";
  }

  const json& j_;
  std::string file_, prefix_;
  std::set<std::string> seen_;
};

void read_sensor(Reader& r, SensorOptions& s) {
  const json* blocks = r.array("beam_blocks");
  TORCH_CHECK(blocks && !blocks->empty(), r.file(), ": ", r.path("beam_blocks"),
              ": expected a non-empty array of {beams, top_deg, bottom_deg}");
  s.blocks.clear();
  for (size_t i = 0; i < blocks->size(); ++i) {
    Reader b((*blocks)[i], r.file(), r.path("beam_blocks[" + std::to_string(i) + "]"));
    BeamBlock block;
    b.integer("beams", block.beams, 1, 512);
    b.number("top_deg", block.top_deg, -90, 90);
    b.number("bottom_deg", block.bottom_deg, -90, 90);
    b.required("beams");
    b.required("top_deg");
    b.required("bottom_deg");
    b.finish();
    TORCH_CHECK(block.top_deg >= block.bottom_deg, r.file(), ": ",
                r.path("beam_blocks[" + std::to_string(i) + "]"),
                ": expected top_deg >= bottom_deg");
    s.blocks.push_back(block);
  }
  r.integer("azimuth_steps", s.azimuth_steps, 16, 20000);
  r.number("mount_height", s.mount_height, 0.1, 10);
  r.number("ground_z", s.ground_z, -10, 10);
  r.number("min_range", s.min_range, 0, 10);
  r.number("max_range", s.max_range, 5, 500);
  r.number("range_noise", s.range_noise, 0, 1);
  r.number("dropout", s.dropout, 0, 1);
  r.number("min_power", s.min_power, 0, 1);
  r.number("intensity_noise", s.intensity_noise, 0, 1);
  r.finish();
}

void read_scene(Reader& r, SceneOptions& s) {
  r.integer("lanes", s.lanes, 1, 8);
  r.number("lane_width", s.lane_width, 2, 6);
  r.number("ego_lane", s.ego_lane, 0, 7);
  r.number("kerb_height", s.kerb_height, 0, 0.5);
  r.number("sidewalk_width", s.sidewalk_width, 0.5, 10);
  r.number("building_gap_prob", s.building_gap_prob, 0, 1);
  r.number("building_setback", s.building_setback, 0, 30);
  r.number("poles_per_100m", s.poles_per_100m, 0, 100);
  r.number("trees_per_100m", s.trees_per_100m, 0, 100);
  r.number("ground_slope", s.ground_slope, 0, 0.1);
  r.number("ground_roughness", s.ground_roughness, 0, 0.2);
  r.number("extent", s.extent, 10, 300);
  r.finish();
  TORCH_CHECK(s.ego_lane < s.lanes, r.file(), ": ", r.path("ego_lane"), ": expected < lanes");
}

void read_size(Reader& r, const char* key, SizeStats& s) {
  const json* v = r.required(key);
  TORCH_CHECK(v->is_object(), r.file(), ": ", r.path(key), ": expected {\"mean\": m, \"std\": s}");
  Reader sr(*v, r.file(), r.path(key));
  sr.number("mean", s.mean, 0.05, 30);
  sr.number("std", s.std, 0, 10);
  sr.required("mean");
  sr.required("std");
  sr.finish();
}

void read_rain(Reader& r, RainOptions& o) {
  r.number("extinction_a", o.extinction_a, 0, 1);
  r.number("extinction_b", o.extinction_b, 0, 2);
  r.number("scatter_s", o.scatter_s, 0, 1);
  r.number("scatter_b", o.scatter_b, 0, 2);
  r.number("scatter_mean_range", o.scatter_mean_range, 0.1, 50);
  r.number("scatter_max_range", o.scatter_max_range, 0.5, 50);
  r.number("noise_k", o.noise_k, 0, 1);
  r.number("noise_r0", o.noise_r0, 1, 1000);
  r.finish();
}

void read_fog(Reader& r, FogOptions& o) {
  r.number("backscatter_length", o.backscatter_length, 0, 100);
  r.finish();
}

}  // namespace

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

DomainConfig parse_domain_config(const std::string& text, const std::string& file) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    TORCH_CHECK(false, file, ": invalid JSON: ", e.what());
  }
  DomainConfig c;
  c.source_file = file;
  Reader r(j, file, "");
  r.string("name", c.name);
  TORCH_CHECK(!c.name.empty(), file, ": name: expected a non-empty string");
  std::string fov = "360";
  r.string("label_fov", fov);
  TORCH_CHECK(fov == "front_camera" || fov == "360", file,
              ": label_fov: expected \"front_camera\" or \"360\", got \"", fov, "\"");
  c.label_fov = fov == "front_camera" ? LabelFov::FrontCamera : LabelFov::Full;
  r.number("label_range", c.label_range, 5, 500);
  r.number("val_fraction", c.val_fraction, 0, 1);
  r.integer("image_width", c.image_width, 16, 10000);
  r.integer("image_height", c.image_height, 16, 10000);

  const json* sensor = r.required("sensor");
  Reader sr(*sensor, file, "sensor");
  read_sensor(sr, c.sensor);
  if (const json* scene = r.object("scene")) {
    Reader sc(*scene, file, "scene");
    read_scene(sc, c.scene);
  }
  if (const json* rain = r.object("rain")) {
    Reader rr(*rain, file, "rain");
    read_rain(rr, c.rain);
  }
  if (const json* fog = r.object("fog")) {
    Reader fr(*fog, file, "fog");
    read_fog(fr, c.fog);
  }
  const json* classes = r.required("classes");
  TORCH_CHECK(classes->is_object() && !classes->empty(), file,
              ": classes: expected a non-empty object {class name: {...}}");
  for (auto it = classes->begin(); it != classes->end(); ++it) {
    if (!it.key().empty() && it.key()[0] == '_') continue;
    TORCH_CHECK(it.key() == "Car" || it.key() == "Pedestrian" || it.key() == "Cyclist", file,
                ": classes.", it.key(), ": unknown class (expected Car, Pedestrian or Cyclist)");
    Reader cr(it.value(), file, "classes." + it.key());
    ClassOptions co;
    co.name = it.key();
    cr.number("per_frame", co.per_frame, 0, 200);
    cr.required("per_frame");
    read_size(cr, "length", co.length);
    read_size(cr, "width", co.width);
    read_size(cr, "height", co.height);
    cr.finish();
    c.classes.push_back(co);
  }
  r.finish();
  return c;
}

DomainConfig load_domain_config(const std::string& path) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "cannot open domain preset '", path, "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_domain_config(ss.str(), path);
}

}  // namespace stal3d::sim
