#include "stal3d/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "stal3d/sim/cross_street.h"
#include "stal3d/sim/object_models.h"
#include "stal3d/sim/road_curve.h"
#include "stal3d/sim/roundabout.h"
#include "stal3d/sim/street_clutter.h"
#include "stal3d/sim/street_layout.h"
#include "stal3d/sim/volume_scatter.h"

namespace stal3d::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// `cross`: an intersection, where the main street's sidewalks and facades stop (cross_street.h).
void add_static_clutter(const DomainConfig& cfg, const Street& st, const Ground& g, const CrossStreet* cross,
                        std::mt19937_64& rng, Scene& scene, Occupancy& occ) {
  const SceneOptions& s = cfg.scene;
  const double E = s.extent;
  // Raised sidewalks in 10 m steps (their tops follow the sloped ground); the road-side faces are
  // the kerbs.
  for (double x = -E; x < E; x += 10) {
    for (const int side : {-1, 1}) {
      const double y = side < 0 ? st.road_right - st.walk_width / 2 : st.road_left + st.walk_width / 2;
      if (cross) {
        const auto road = cross->x_cut(y - st.walk_width / 2, y + st.walk_width / 2, cross->road_half);
        for (const auto& [lo, hi] : cut_interval(x, x + 10, road[0], road[1])) {
          const double top = g.height((lo + hi) / 2, y) + s.kerb_height;
          scene.primitives.push_back(make_box({(lo + hi) / 2, y, top - 0.25}, {(hi - lo) / 2, st.walk_width / 2, 0.25},
                                              0, 0.25f, -1));
        }
        continue;
      }
      const double top = g.height(x + 5, y) + s.kerb_height;
      scene.primitives.push_back(make_box({x + 5, y, top - 0.25}, {5, st.walk_width / 2, 0.25}, 0,
                                          0.25f, -1));
    }
  }
  // Facades: blocks of 8-30 m with open gaps between them.
  for (const int side : {-1, 1}) {
    const double setback = s.building_setback + uniform(rng, 0, 3);
    double x = -E;
    while (x < E) {
      const FacadeBlock block = draw_facade_block(s, rng);
      const double len = block.length;
      if (block.built) {
        const double depth = 8, height = block.height;
        const double inner = side < 0 ? st.road_right - st.walk_width - setback
                                      : st.road_left + st.walk_width + setback;
        const double yc = inner + side * depth / 2, xc = x + len / 2;
        const double bottom = g.height(xc, yc) - 1.0;
        const float reflectivity = block.reflectivity;
        if (!cross) {
          scene.primitives.push_back(make_box({xc, yc, bottom + height / 2}, {len / 2, depth / 2, height / 2}, 0,
                                              reflectivity, -1));
          add_facade_windows(s.clutter.window_fraction, s.clutter.door_fraction,
                             FacadeFace::along_x(x, len, inner, side, bottom, height), rng, scene.primitives);
        } else {
          // The block ends at the cross street's sidewalk (a corner building).
          const auto block = cross->x_cut(std::min(inner, inner + side * depth), std::max(inner, inner + side * depth),
                                          cross->road_half + cross->walk);
          for (const auto& [lo, hi] : cut_interval(x, x + len, block[0], block[1])) {
            scene.primitives.push_back(make_box({(lo + hi) / 2, yc, bottom + height / 2},
                                                {(hi - lo) / 2, depth / 2, height / 2}, 0, reflectivity, -1));
            add_facade_windows(s.clutter.window_fraction, s.clutter.door_fraction,
                               FacadeFace::along_x(lo, hi - lo, inner, side, bottom, height), rng, scene.primitives);
          }
        }
      }
      x += len + uniform(rng, 0, 4);
    }
  }
  // Poles close to the kerb, trees a little further in.
  const size_t first_clutter = scene.primitives.size();
  const double along = 2 * E / 100;
  const int poles = poisson(rng, s.poles_per_100m * along);
  for (int i = 0; i < poles; ++i) {
    const int side = uniform(rng, 0, 1) < 0.5 ? -1 : 1;
    const double x = uniform(rng, -E, E), y = side < 0 ? st.road_right - 0.5 : st.road_left + 0.5;
    const double r = uniform(rng, 0.06, 0.15), h = uniform(rng, 3, 9);
    const double bottom = g.height(x, y) + s.kerb_height - 0.05;
    scene.primitives.push_back(make_cylinder({x, y, bottom + h / 2}, r, h / 2, 0.4f, -1));
    occ.add({x, y, bottom + h / 2, 2 * r + 0.1, 2 * r + 0.1, h, 0});
  }
  const int trees = poisson(rng, s.trees_per_100m * along);
  for (int i = 0; i < trees; ++i) {
    const int side = uniform(rng, 0, 1) < 0.5 ? -1 : 1;
    const double x = uniform(rng, -E, E);
    const double y = side < 0 ? st.road_right - 0.7 * st.walk_width : st.road_left + 0.7 * st.walk_width;
    const double bottom = g.height(x, y) + s.kerb_height - 0.05;
    const Tree tree = add_tree(s.clutter, x, y, bottom, rng, scene.primitives);
    occ.add({x, y, bottom + tree.trunk / 2, 2 * tree.radius + 0.2, 2 * tree.radius + 0.2, tree.trunk, 0});
  }
  add_street_clutter(s, st, g, rng, scene, occ);
  if (cross) clear_cross_street(st, *cross, scene.primitives, first_clutter);
}

// Where an object of the class goes: (x, y, heading, on_sidewalk).
struct Pose {
  double x, y, heading;
  bool raised;
  bool parked = false;  // a car at the kerb
};

Pose propose_pose(const std::string& cls, const std::array<double, 3>& size, const Street& st,
                  double E, std::mt19937_64& rng) {
  const double x = uniform(rng, -0.9 * E, 0.9 * E);
  const double w = size[1];
  const double u = uniform(rng, 0, 1);
  auto lane_heading = [&](int lane) {
    if (st.lanes == 1) return uniform(rng, 0, 1) < 0.5 ? 0.0 : kPi;
    return lane < st.lanes / 2.0 ? 0.0 : kPi;  // drive on the right
  };
  if (cls == "Car") {
    if (u < 0.6) {
      const int lane = std::uniform_int_distribution<int>(0, st.lanes - 1)(rng);
      const double y = st.road_right + (lane + 0.5) * st.lane_width + normal(rng, 0, 0.25);
      return {x, y, lane_heading(lane) + normal(rng, 0, 0.04), false};
    }
    const bool right = uniform(rng, 0, 1) < 0.5;  // parked at a kerb
    const double y = right ? st.road_right + w / 2 + 0.2 : st.road_left - w / 2 - 0.2;
    return {x, y, (uniform(rng, 0, 1) < 0.5 ? 0.0 : kPi) + normal(rng, 0, 0.03), false, true};
  }
  if (cls == "Pedestrian") {
    if (u < 0.85) {
      const bool right = uniform(rng, 0, 1) < 0.5;
      const double off = uniform(rng, 0.4, st.walk_width - 0.4);
      return {x, right ? st.road_right - off : st.road_left + off, uniform(rng, -kPi, kPi), true};
    }
    return {x, uniform(rng, st.road_right + 0.5, st.road_left - 0.5),
            (uniform(rng, 0, 1) < 0.5 ? 0.5 : -0.5) * kPi + normal(rng, 0, 0.2), false};
  }
  // Cyclist: along the kerb in the outer lanes, sometimes on the sidewalk.
  const bool right = uniform(rng, 0, 1) < 0.5;
  if (u < 0.8) {
    const double y = right ? st.road_right + 0.8 : st.road_left - 0.8;
    return {x, y, (right ? 0.0 : kPi) + normal(rng, 0, 0.05), false};
  }
  const double off = uniform(rng, 0.5, st.walk_width - 0.5);
  return {x, right ? st.road_right - off : st.road_left + off, uniform(rng, 0, 1) < 0.5 ? 0.0 : kPi, true};
}

CarShape draw_shape(const std::vector<std::pair<CarShape, double>>& shapes, std::mt19937_64& rng) {
  double total = 0;
  for (const auto& [shape, weight] : shapes) total += weight;
  double u = uniform(rng, 0, total);
  for (const auto& [shape, weight] : shapes) {
    if (u < weight) return shape;
    u -= weight;
  }
  return shapes.back().first;  // u rounded onto the total
}

}  // namespace

double Ground::height(double x, double y) const { return z0 + slope_x * x; }

float Ground::reflectivity_at(double x, double y, float asphalt) const {
  if (patch <= 0) return asphalt;
  const auto i = static_cast<std::int64_t>(std::floor(x / patch)), j = static_cast<std::int64_t>(std::floor(y / patch));
  const double u = hash_uniform(hash_key(seed, static_cast<std::uint64_t>(i), static_cast<std::uint64_t>(j)));
  return static_cast<float>(reflectivity_lo + u * (reflectivity_hi - reflectivity_lo));
}

double Ground::ripple_at(double x, double y) const {
  if (ripple == 0) return 0;
  return ripple * (std::sin(0.45 * x + phase_x) * std::sin(0.6 * y + phase_y) +
                   0.5 * std::sin(2.1 * x + phase_y) * std::sin(1.7 * y + phase_x));
}

std::array<double, 3> sample_size(const ClassOptions& c, std::mt19937_64& rng) {
  std::array<double, 3> out{};
  const SizeStats* stats[3] = {&c.length, &c.width, &c.height};
  for (int k = 0; k < 3; ++k) {
    const double m = stats[k]->mean, s = stats[k]->std;
    const double v = m + s * std::clamp(normal(rng, 0, 1), -2.5, 2.5);
    out[k] = std::max(v, 0.2 * m);
  }
  return out;
}

Scene empty_scene(const DomainConfig& config, bool flat) {
  Scene scene;
  scene.ground.z0 = config.sensor.ground_z;
  if (!flat) {
    scene.ground.slope_x = config.scene.ground_slope;
    scene.ground.ripple = config.scene.ground_roughness;
  }
  scene.sensor = {0, 0, config.sensor.ground_z + config.sensor.mount_height};
  return scene;
}

Scene generate_scene(const DomainConfig& config, std::mt19937_64& rng) {
  Scene scene = empty_scene(config, true);
  Ground& g = scene.ground;
  g.slope_x = uniform(rng, -config.scene.ground_slope, config.scene.ground_slope);
  g.ripple = config.scene.ground_roughness;
  g.phase_x = uniform(rng, 0, 2 * kPi);
  g.phase_y = uniform(rng, 0, 2 * kPi);
  const Street st = street_of(config.scene);

  Occupancy occ;
  // The ego vehicle under the sensor.
  occ.add({0, 0, g.z0 + 0.8, 4.6, 2.0, 1.6, 0});
  const std::optional<CrossStreet> cross = draw_cross_street(config.scene, rng);
  add_static_clutter(config, st, g, cross ? &*cross : nullptr, rng, scene, occ);
  // The cross street's buildings reach as far as the labels do across the main street.
  const double reach = std::min(config.scene.extent, 45.0);
  if (cross) {
    add_cross_street(config.scene, st, g, *cross, reach, rng, scene, occ);
    scene.cross_street_x = cross->x0;
    scene.cross_street_angle = cross->heading();
  }
  // A roundabout only on a street without a cross street (and no draw for presets without them).
  const std::optional<Roundabout> round = cross ? std::nullopt : draw_roundabout(config.scene, st, rng);
  if (round) {
    clear_roundabout(*round, scene.primitives, 0);
    occ.clear_disc(round->x, round->y, round->clear());
    add_roundabout(config.scene, st, g, *round, rng, scene);
    scene.roundabout_x = round->x;
    scene.roundabout_y = round->y;
    scene.roundabout_island = round->island;
    scene.roundabout_outer = round->outer();
  }

  // Per object: its class when it travels (on the roadway, not parked), else null.
  std::vector<const ClassOptions*> travelling;
  for (const ClassOptions& c : config.classes) {
    const int count = poisson(rng, c.per_frame);
    for (int i = 0; i < count; ++i) {
      const auto size = sample_size(c, rng);
      for (int attempt = 0; attempt < 20; ++attempt) {
        Pose pose;
        bool on_ring = false;
        if (cross && c.name == "Car" && uniform(rng, 0, 1) < config.scene.cross_traffic_share) {
          const auto [x, y, heading] = cross_street_car_pose(st, *cross, reach, rng);
          pose = {x, y, heading, false};
        } else if (round && c.name == "Car" && uniform(rng, 0, 1) < config.scene.roundabout_traffic_share) {
          const auto [x, y, heading] = roundabout_car_pose(*round, rng);
          pose = {x, y, heading, false};
          on_ring = true;
        } else {
          pose = propose_pose(c.name, size, st, config.scene.extent, rng);
        }
        // Nothing of the straight street inside the roundabout: it would stand on the island or
        // cross the ring.
        if (round && !on_ring && std::hypot(pose.x - round->x, pose.y - round->y) < round->clear() + size[0] / 2) continue;
        // No sidewalk where the cross street runs.
        if (cross && pose.raised && std::abs(cross->across(pose.x, pose.y)) < cross->road_half + cross->walk) continue;
        const double bottom = g.height(pose.x, pose.y) + (pose.raised ? config.scene.kerb_height : 0.0);
        const std::array<double, 7> box{pose.x, pose.y, bottom + size[2] / 2, size[0], size[1], size[2],
                                        wrap_angle(pose.heading)};
        // An open door needs its room beside the car (only presets that open doors draw this).
        std::optional<OpenDoor> door;
        if (pose.parked && c.open_door_prob > 0 && uniform(rng, 0, 1) < c.open_door_prob)
          door = OpenDoor{uniform(rng, 0, 1) < 0.5 ? 1 : -1, uniform(rng, 25, 65) * kPi / 180};
        std::array<double, 7> room = box;
        if (door) {
          const double reach = OpenDoor::reach(box[3], door->angle), side = door->side;
          room[0] -= side * std::sin(box[6]) * reach / 2;
          room[1] += side * std::cos(box[6]) * reach / 2;
          room[4] += reach;
        }
        if (!occ.free(room, 0.3)) continue;
        occ.add(room);
        const int id = static_cast<int>(scene.objects.size());
        const CarShape shape = c.shapes.empty() ? CarShape::kClassic : draw_shape(c.shapes, rng);
        scene.objects.push_back({c.name, box, shape, door ? door->side : 0});
        travelling.push_back(c.travels() && !pose.raised && !pose.parked ? &c : nullptr);
        append_object_parts(c.name, box, id, rng, scene.primitives, shape, door ? &*door : nullptr);
        break;
      }
    }
  }
  if (const std::optional<RoadCurve> curve = draw_road_curve(config.scene, rng)) {
    bend_scene(*curve, scene);
    scene.curve_radius = curve->radius;
  }
  // Only scenes with scattering volumes or ground materials draw their seeds: the other presets
  // keep their stream.
  if (std::any_of(scene.primitives.begin(), scene.primitives.end(), [](const Primitive& p) { return p.density > 0; }))
    scene.volume_seed = rng();
  const SceneOptions& s = config.scene;
  if (s.ground_patch > 0) {
    g.patch = s.ground_patch;
    g.reflectivity_lo = static_cast<float>(s.ground_reflectivity[0]);
    g.reflectivity_hi = static_cast<float>(s.ground_reflectivity[1]);
    g.seed = rng();
  }
  // Drawn last, from their own seed, and only when a class travels: the scenes themselves are the
  // same with and without the objects' motion.
  if (std::any_of(travelling.begin(), travelling.end(), [](const ClassOptions* c) { return c != nullptr; })) {
    const std::uint64_t motion_seed = rng();
    for (size_t i = 0; i < travelling.size(); ++i) {
      if (travelling[i] == nullptr) continue;
      const auto& v = travelling[i]->speed;
      scene.objects[i].speed = v[0] + hash_uniform(hash_key(motion_seed, i, 0)) * (v[1] - v[0]);
    }
  }
  return scene;
}

}  // namespace stal3d::sim
