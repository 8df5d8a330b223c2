// Object geometry and placement: returns lie on the object's parts, inside its label box; sizes
// follow the configured statistics; objects do not overlap.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <map>
#include <random>

#include "sim_support.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/sim/object_models.h"
#include "stal3d/sim/ray_caster.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/sensor_model.h"

namespace stal3d::test {

TEST(SimObjects, PointsLieOnTheirObjectSurface) {
  sim::DomainConfig c = preset("kitti_like");
  c.sensor.range_noise = 0;
  c.sensor.dropout = 0;
  long checked = 0;
  for (std::uint64_t seed = 0; seed < 2; ++seed) {
    std::mt19937_64 rng(seed);
    const sim::Scene scene = sim::generate_scene(c, rng);
    const sim::CastResult cast = sim::cast_rays(scene, c.sensor);
    std::mt19937_64 noise(seed);
    const sim::PointCloud pc = sim::returns_from_hits(cast, scene.sensor, c.sensor, c.rain, c.fog, {}, noise);
    for (size_t i = 0; i < pc.size(); ++i) {
      const int owner = pc.owner[i];
      if (owner < 0) continue;
      const sim::Vec3 q{pc.xyzi[4 * i], pc.xyzi[4 * i + 1], pc.xyzi[4 * i + 2]};
      double best = 1e9;
      for (const auto& p : scene.primitives)
        if (p.owner == owner) best = std::min(best, sim::surface_distance(p, q));
      ASSERT_LE(best, 0.02) << "point " << i << " of object " << owner;
      // ... and inside the label box (2 cm tolerance).
      const auto& b = scene.objects[owner].box;
      const double dx = q.x - b[0], dy = q.y - b[1], cs = std::cos(b[6]), sn = std::sin(b[6]);
      EXPECT_LE(std::abs(cs * dx + sn * dy), b[3] / 2 + 0.02);
      EXPECT_LE(std::abs(-sn * dx + cs * dy), b[4] / 2 + 0.02);
      EXPECT_LE(std::abs(q.z - b[2]), b[5] / 2 + 0.02);
      ++checked;
    }
  }
  EXPECT_GT(checked, 500);
}

TEST(SimObjects, SampledSizesMatchConfiguredMeans) {
  for (const char* name : {"kitti_like", "waymo_like", "nuscenes_like", "lyft_like"}) {
    const sim::DomainConfig c = preset(name);
    std::mt19937_64 rng(11);
    for (const auto& cls : c.classes) {
      double sum[3] = {0, 0, 0};
      const int n = 2000;
      for (int i = 0; i < n; ++i) {
        const auto s = sim::sample_size(cls, rng);
        for (int k = 0; k < 3; ++k) sum[k] += s[k];
      }
      EXPECT_NEAR(sum[0] / n, cls.length.mean, 0.03 * cls.length.mean) << name << " " << cls.name;
      EXPECT_NEAR(sum[1] / n, cls.width.mean, 0.03 * cls.width.mean) << name << " " << cls.name;
      EXPECT_NEAR(sum[2] / n, cls.height.mean, 0.03 * cls.height.mean) << name << " " << cls.name;
    }
  }
}

TEST(SimObjects, PlacedWithoutCollisions) {
  const sim::DomainConfig c = preset("waymo_like");
  std::mt19937_64 rng(5);
  const sim::Scene scene = sim::generate_scene(c, rng);
  ASSERT_GT(scene.objects.size(), 20u);
  std::vector<double> flat;
  for (const auto& o : scene.objects) flat.insert(flat.end(), o.box.begin(), o.box.end());
  const auto n = static_cast<int64_t>(scene.objects.size());
  const at::Tensor boxes = at::tensor(flat, at::kDouble).reshape({n, 7});
  const at::Tensor iou = ops::boxes_iou_bev(boxes, boxes) - at::eye(n, at::kDouble);
  EXPECT_LE(iou.max().item<double>(), 1e-9);
}


namespace car_shapes {

constexpr sim::CarShape kAll[] = {sim::CarShape::kClassic, sim::CarShape::kSedan, sim::CarShape::kHatchback,
                                  sim::CarShape::kWagon,   sim::CarShape::kSuv,   sim::CarShape::kVan,
                                  sim::CarShape::kPickup};

// The first surface a ray meets among the parts.
bool first_hit(const std::vector<sim::Primitive>& parts, sim::Vec3 o, sim::Vec3 d, sim::Vec3& at) {
  double best = 1e9;
  for (const auto& p : parts) {
    double t;
    sim::Vec3 n;
    if (sim::intersect(p, o, d, 1e-6, best, t, n)) best = t;
  }
  if (best >= 1e9) return false;
  at = o + best * d;
  return true;
}

struct Car {
  std::array<double, 7> box;
  std::vector<sim::Primitive> parts;
  double c, s;
  // Object frame (x forward, y left, z from the box bottom) -> LiDAR frame.
  sim::Vec3 world(double x, double y, double z) const {
    return {box[0] + c * x - s * y, box[1] + s * x + c * y, box[2] - box[5] / 2 + z};
  }
  // Height above the box bottom of the top surface at (x, y) in the object frame (a ray straight
  // down from above the box); -1 when the ray meets nothing.
  double top(double x, double y) const {
    sim::Vec3 at;
    if (!first_hit(parts, world(x, y, box[5] + 1), {0, 0, -1}, at)) return -1;
    return at.z - (box[2] - box[5] / 2);
  }
};

Car make_car(sim::CarShape shape, double yaw) {
  Car car{{12.0, -3.0, -0.9, 4.5, 1.8, 1.6, yaw}, {}, std::cos(yaw), std::sin(yaw)};
  std::mt19937_64 rng(3);
  sim::append_object_parts("Car", car.box, 0, rng, car.parts, shape);
  return car;
}

}  // namespace car_shapes

// Every body type keeps all its surfaces inside the label box: rays from above and from the four
// sides, on a grid over the box, hit only points within it.
TEST(SimCarShapes, EveryBodyTypeStaysInsideItsLabelBox) {
  using namespace car_shapes;
  for (const sim::CarShape shape : kAll) {
    const Car car = make_car(shape, 0.7);
    const double l = car.box[3], w = car.box[4], h = car.box[5];
    int hits = 0;
    auto check = [&](sim::Vec3 o, sim::Vec3 d) {
      sim::Vec3 at;
      if (!first_hit(car.parts, o, d, at)) return;
      ++hits;
      const double dx = at.x - car.box[0], dy = at.y - car.box[1];
      EXPECT_LE(std::abs(car.c * dx + car.s * dy), l / 2 + 1e-6) << sim::car_shape_name(shape);
      EXPECT_LE(std::abs(-car.s * dx + car.c * dy), w / 2 + 1e-6) << sim::car_shape_name(shape);
      EXPECT_LE(std::abs(at.z - car.box[2]), h / 2 + 1e-6) << sim::car_shape_name(shape);
    };
    for (double u = -0.55; u <= 0.55; u += 0.05) {
      for (double v = -0.05; v <= 1.05; v += 0.05) {
        check(car.world(u * l, 0.3 * w, h + 1), {0, 0, -1});
        check(car.world(u * l, (v - 0.5) * w, h + 1), {0, 0, -1});
        // Horizontal rays across the box, from both sides and both ends.
        const sim::Vec3 side{-car.s, car.c, 0}, ahead{car.c, car.s, 0};
        check(car.world(u * l, -w, v * h), side);
        check(car.world(u * l, w, v * h), -1.0 * side);
        check(car.world(-l, u * w, v * h), ahead);
        check(car.world(l, u * w, v * h), -1.0 * ahead);
      }
    }
    EXPECT_GT(hits, 500) << sim::car_shape_name(shape);
  }
}

// The body types differ where real ones do: the roof over the rear quarter (a sedan's trunk, a
// pickup's bed, against the hatchback's, estate's, SUV's and van's cabin that runs to the rear),
// the roof over the bonnet (only the van's cabin reaches it), the pickup's bed walls.
TEST(SimCarShapes, BodyTypesHaveTheirSilhouettes) {
  using namespace car_shapes;
  for (const sim::CarShape shape : kAll) {
    const Car car = make_car(shape, -2.1);
    const double l = car.box[3], w = car.box[4], h = car.box[5];
    const std::string name = sim::car_shape_name(shape);
    const double rear = car.top(-0.42 * l, 0), front = car.top(0.3 * l, 0);
    const bool long_cabin = shape == sim::CarShape::kHatchback || shape == sim::CarShape::kWagon ||
                            shape == sim::CarShape::kSuv || shape == sim::CarShape::kVan;
    if (long_cabin) {
      EXPECT_NEAR(rear, h, 1e-6) << name << ": the cabin runs over the rear";
    } else {
      EXPECT_LT(rear, 0.6 * h) << name << ": a trunk or a bed at the rear";
      EXPECT_GT(rear, 0.4 * h) << name;
    }
    if (shape == sim::CarShape::kVan) {
      EXPECT_NEAR(front, h, 1e-6) << name << ": the cabin reaches over the front axle";
    } else {
      EXPECT_LT(front, 0.65 * h) << name << ": a bonnet in front of the cabin";
    }
    // The middle of every car is its roof.
    EXPECT_NEAR(car.top(0, 0), h, 1e-6) << name;
    // A pickup's bed: open in the middle, walled at the sides; a sedan's rear is its
    // trunk, the same height at the side as in the middle.
    const double edge = car.top(-0.3 * l, 0.49 * w), middle = car.top(-0.3 * l, 0);
    if (shape == sim::CarShape::kPickup) {
      EXPECT_NEAR(edge, 0.72 * h, 1e-6) << name;
      EXPECT_NEAR(middle, 0.55 * h, 1e-6) << name;
    } else if (shape == sim::CarShape::kSedan) {
      EXPECT_NEAR(edge, middle, 1e-6) << name;
    }
  }
  // The SUV stands higher than the sedan: a horizontal ray through the middle at 18 % of the
  // height passes under the SUV's body.
  for (const auto& [shape, hits] : {std::pair{sim::CarShape::kSedan, true}, std::pair{sim::CarShape::kSuv, false}}) {
    const Car car = make_car(shape, 0.0);
    sim::Vec3 at;
    EXPECT_EQ(first_hit(car.parts, car.world(0, -3, 0.18 * car.box[5]), {0, 1, 0}, at), hits)
        << sim::car_shape_name(shape);
  }
}

// A preset's mix gives each body type its share of the cars; without a mix every car is classic
// and the scene is the one the preset always made (the same random stream).
TEST(SimCarShapes, ScenesDrawBodyTypesByTheirWeights) {
  sim::DomainConfig c = preset("kitti_like");
  for (auto& cls : c.classes)
    if (cls.name == "Car") cls.shapes = {{sim::CarShape::kSedan, 1}, {sim::CarShape::kVan, 3}, {sim::CarShape::kSuv, 0}};
  std::map<sim::CarShape, int> count;
  int cars = 0;
  for (std::uint64_t seed = 0; seed < 80; ++seed) {
    std::mt19937_64 rng(seed);
    for (const auto& o : sim::generate_scene(c, rng).objects) {
      if (o.cls != "Car") {
        EXPECT_EQ(o.shape, sim::CarShape::kClassic);
        continue;
      }
      ++count[o.shape];
      ++cars;
    }
  }
  ASSERT_GT(cars, 400);
  EXPECT_EQ(count[sim::CarShape::kSuv], 0);
  EXPECT_EQ(count[sim::CarShape::kClassic], 0);
  // Binomial share 0.75: 4 standard deviations at 400 cars is 0.087.
  EXPECT_NEAR(static_cast<double>(count[sim::CarShape::kVan]) / cars, 0.75, 4 * std::sqrt(0.75 * 0.25 / cars));

  const sim::DomainConfig plain = preset("kitti_like");
  std::mt19937_64 r1(9), r2(9);
  const sim::Scene a = sim::generate_scene(plain, r1);
  for (const auto& o : a.objects) EXPECT_EQ(o.shape, sim::CarShape::kClassic);
  sim::DomainConfig one = plain;
  for (auto& cls : one.classes)
    if (cls.name == "Car") cls.shapes = {{sim::CarShape::kClassic, 1}};
  const sim::Scene b = sim::generate_scene(one, r2);
  // With a mix the scene draws one more number per car, so the streams part.
  EXPECT_NE(r1(), r2());
  ASSERT_FALSE(a.objects.empty());
  EXPECT_EQ(a.objects[0].box, b.objects[0].box);
}

}  // namespace stal3d::test

namespace stal3d::test {

// An open door is the one part outside the label box: it stands on its side, reaching out by
// OpenDoor::reach at most, from the hinge at the front of the cabin backwards; the rest of the
// car is as without it.
TEST(SimCarDoors, AnOpenDoorSticksOutOfItsSideOnly) {
  using namespace car_shapes;
  const double yaw = 0.6, angle = 50 * 3.14159265358979323846 / 180;
  for (const int side : {1, -1}) {
    const sim::OpenDoor door{side, angle};
    Car car{{12.0, -3.0, -0.9, 4.5, 1.8, 1.6, yaw}, {}, std::cos(yaw), std::sin(yaw)};
    std::mt19937_64 rng(3);
    sim::append_object_parts("Car", car.box, 0, rng, car.parts, sim::CarShape::kSedan, &door);
    const Car closed = make_car(sim::CarShape::kSedan, yaw);
    ASSERT_EQ(car.parts.size(), closed.parts.size() + 2);  // the panel and its window frame
    const double l = car.box[3], w = car.box[4], h = car.box[5], reach = sim::OpenDoor::reach(l, angle);
    int outside = 0;
    double widest = 0, front = -1e9, back = 1e9;
    // Rays straight down over a grid that covers the box and the door's room on both sides.
    for (double u = -0.6; u <= 0.6; u += 0.01) {
      for (double v = -1.5; v <= 1.5; v += 0.01) {
        sim::Vec3 at;
        if (!first_hit(car.parts, car.world(u * l, v * w, h + 1), {0, 0, -1}, at)) continue;
        const double dx = at.x - car.box[0], dy = at.y - car.box[1];
        const double x = car.c * dx + car.s * dy, y = -car.s * dx + car.c * dy;
        if (std::abs(y) <= w / 2 + 1e-6) continue;
        ++outside;
        EXPECT_GT(side * y, 0) << "the door stands on its own side";
        widest = std::max(widest, std::abs(y) - w / 2);
        front = std::max(front, x);
        back = std::min(back, x);
        EXPECT_LT(at.z - (car.box[2] - h / 2), h) << "below the roof";
      }
    }
    EXPECT_GT(outside, 20) << "side " << side;
    EXPECT_LE(widest, reach + 1e-6);
    EXPECT_GT(widest, reach - 0.06);  // the door's far edge, seen from above
    // From the hinge at the cabin's front (a sedan's: 0.18 l) backwards by the door's length
    // projected on the car's axis.
    EXPECT_NEAR(front, 0.18 * l, 0.05);
    EXPECT_NEAR(front - back, std::min(1.1, 0.25 * l) * std::cos(angle), 0.06);
  }
}

// Speeds go to the objects on the roadway that are not parked, inside the class's range, and
// change nothing else in the scene: the same boxes and parts as without them.
TEST(SimObjectMotion, OnlyObjectsOnTheRoadwayTravelAndTheSceneStaysAsItWas) {
  sim::DomainConfig plain = preset("kitti_like");
  // Every parked car opens a door: a car with a door is a parked one.
  for (auto& cls : plain.classes)
    if (cls.name == "Car") cls.open_door_prob = 1;
  sim::DomainConfig moving = plain;
  for (auto& cls : moving.classes)
    if (cls.name == "Car") cls.speed = {3, 12};
  int travelling = 0, parked = 0;
  for (std::uint64_t seed = 0; seed < 30; ++seed) {
    std::mt19937_64 r1(seed), r2(seed);
    const sim::Scene a = sim::generate_scene(plain, r1), b = sim::generate_scene(moving, r2);
    ASSERT_EQ(a.objects.size(), b.objects.size());
    ASSERT_EQ(a.primitives.size(), b.primitives.size());
    for (size_t k = 0; k < a.objects.size(); ++k) {
      EXPECT_EQ(a.objects[k].box, b.objects[k].box) << "seed " << seed << " object " << k;
      EXPECT_EQ(a.objects[k].speed, 0);
      const auto& o = b.objects[k];
      if (o.cls != "Car") {
        EXPECT_EQ(o.speed, 0) << "only the class with a speed range travels";
        continue;
      }
      if (o.open_door != 0) {
        ++parked;
        EXPECT_EQ(o.speed, 0) << "seed " << seed << ": a parked car travels";
      } else {
        ++travelling;
        EXPECT_GE(o.speed, 3) << "seed " << seed << ": a car in a lane stands";
        EXPECT_LE(o.speed, 12);
      }
    }
  }
  EXPECT_GT(travelling, 30);
  EXPECT_GT(parked, 15);  // the 40 % at a kerb
}

TEST(SimCarDoors, OnlyParkedCarsOpenTheirDoorsAndTheDoorsHaveRoom) {
  sim::DomainConfig c = preset("kitti_like");
  for (auto& cls : c.classes)
    if (cls.name == "Car") cls.open_door_prob = 1;
  int open = 0, moving = 0;
  for (std::uint64_t seed = 0; seed < 30; ++seed) {
    std::mt19937_64 rng(seed);
    const sim::Scene scene = sim::generate_scene(c, rng);
    for (size_t k = 0; k < scene.objects.size(); ++k) {
      const auto& o = scene.objects[k];
      if (o.cls != "Car") {
        EXPECT_EQ(o.open_door, 0);
        continue;
      }
      // Parked cars stand at a kerb, |y| beyond the driving lanes; the others drive.
      const bool door = o.open_door != 0;
      open += door;
      moving += !door;
      if (!door) continue;
      // No other object's box where the door stands (its parts that leave the car's box).
      for (const auto& p : scene.primitives) {
        if (p.owner != static_cast<int>(k)) continue;
        const double dx = p.centre.x - o.box[0], dy = p.centre.y - o.box[1];
        if (std::abs(-std::sin(o.box[6]) * dx + std::cos(o.box[6]) * dy) <= o.box[4] / 2) continue;
        for (size_t j = 0; j < scene.objects.size(); ++j) {
          if (j == k) continue;
          const auto& b = scene.objects[j].box;
          const double ex = p.centre.x - b[0], ey = p.centre.y - b[1];
          const bool inside = std::abs(std::cos(b[6]) * ex + std::sin(b[6]) * ey) < b[3] / 2 &&
                              std::abs(-std::sin(b[6]) * ex + std::cos(b[6]) * ey) < b[4] / 2;
          EXPECT_FALSE(inside) << "seed " << seed << ": car " << k << "'s door inside object " << j;
        }
      }
    }
  }
  EXPECT_GT(open, 30);
  EXPECT_GT(moving, 30);  // the 60 % of cars in the lanes keep their doors shut

  // Without the key nothing is drawn: the same scene as before, door or no door option.
  const sim::DomainConfig plain = preset("kitti_like");
  std::mt19937_64 r1(4), r2(4);
  sim::DomainConfig zero = plain;
  for (auto& cls : zero.classes)
    if (cls.name == "Car") cls.open_door_prob = 0;
  const sim::Scene a = sim::generate_scene(plain, r1), b = sim::generate_scene(zero, r2);
  EXPECT_EQ(a.primitives.size(), b.primitives.size());
  EXPECT_EQ(r1(), r2());
}

}  // namespace stal3d::test
