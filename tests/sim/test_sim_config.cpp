// Domain presets: all four load, and malformed ones fail naming the file and the key.
#include <gtest/gtest.h>

#include "sim_support.h"
#include "support.h"

namespace stal3d::test {

TEST(SimConfig, PresetsLoad) {
  for (const char* name : {"kitti_like", "waymo_like", "nuscenes_like", "lyft_like", "kitti_like_urban",
                           "nuscenes_like_urban", "sustech_like_urban", "argoverse2_like_urban"}) {
    const sim::DomainConfig c = preset(name);
    EXPECT_EQ(c.name, name);
    EXPECT_EQ(c.classes.size(), 3u) << name;
  }
  // The urban variants add the clutter; kitti_like_urban takes the HDL-64E lasers' own elevations
  // and origins measured on the real frames, nuscenes_like_urban the HDL-32E's measured beams (the
  // same counts still).
  for (const auto& [urban, base] : {std::pair{"kitti_like_urban", "kitti_like"}, std::pair{"nuscenes_like_urban", "nuscenes_like"},
                                    std::pair{"sustech_like_urban", "lyft_like"}}) {
    EXPECT_EQ(preset(urban).sensor.elevations_deg().size(), preset(base).sensor.elevations_deg().size()) << urban;
    EXPECT_TRUE(preset(urban).scene.clutter.any()) << urban;
    EXPECT_FALSE(preset(base).scene.clutter.any()) << base;
  }
  const auto kitti = preset("kitti_like");
  const auto e = kitti.sensor.elevations_deg();
  ASSERT_EQ(e.size(), 64u);
  EXPECT_DOUBLE_EQ(e.front(), 2.0);
  EXPECT_DOUBLE_EQ(e.back(), -24.8);
  EXPECT_EQ(kitti.label_fov, sim::LabelFov::FrontCamera);
  EXPECT_EQ(preset("nuscenes_like").sensor.elevations_deg().size(), 32u);
  const auto urban = preset("kitti_like_urban").sensor;
  EXPECT_DOUBLE_EQ(urban.elevations_deg().front(), 1.94);
  EXPECT_DOUBLE_EQ(urban.elevations_deg().back(), -25.0);
  EXPECT_DOUBLE_EQ(urban.origin_height(0), 0.209);
  EXPECT_DOUBLE_EQ(urban.origin_height(63), 0.116);
  EXPECT_EQ(kitti.sensor.origin_height(0), 0.0);
  EXPECT_DOUBLE_EQ(preset("nuscenes_like_urban").sensor.elevations_deg().front(), 10.67);
  // Argoverse 2's two heads one after the other, each highest first, the lower one 0.11 m down;
  // its streets' facades taller than the default 4-20 m.
  const auto av2 = preset("argoverse2_like_urban");
  EXPECT_EQ(av2.name, "argoverse2_like_urban");
  const auto heads = av2.sensor.elevations_deg();
  ASSERT_EQ(heads.size(), 64u);
  EXPECT_DOUBLE_EQ(heads[0], 15.0);
  EXPECT_DOUBLE_EQ(heads[31], -25.0);
  EXPECT_DOUBLE_EQ(heads[32], 24.98);
  EXPECT_DOUBLE_EQ(heads[63], -15.02);
  EXPECT_DOUBLE_EQ(av2.sensor.origin_height(31), 0.0);
  EXPECT_DOUBLE_EQ(av2.sensor.origin_height(32), -0.11);
  EXPECT_TRUE(av2.scene.clutter.any());
  EXPECT_EQ(av2.scene.building_height[1], 40);
  EXPECT_EQ(kitti.scene.building_height[0], 4);
  EXPECT_EQ(kitti.scene.building_height[1], 20);
}

const char* kMinimal = R"({"name": "t", "sensor": {"beam_blocks": [{"beams": 4, "top_deg": 0, "bottom_deg": -10}]},
  "classes": {"Car": {"per_frame": 1, "length": {"mean": 4, "std": 0.1}, "width": {"mean": 2, "std": 0.1},
  "height": {"mean": 1.5, "std": 0.1}}} EXTRA})";

std::string with(const std::string& extra) {
  std::string s = kMinimal;
  s.replace(s.find(" EXTRA"), 6, extra);
  return s;
}

TEST(SimConfig, Errors) {
  EXPECT_NO_THROW(sim::parse_domain_config(with(""), "t.json"));
  EXPECT_NO_THROW(sim::parse_domain_config(with(", \"_sources\": {\"x\": 1}"), "t.json"));
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(with(", \"colour\": 1"), "t.json"), "t.json: colour: unknown key");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(with(", \"scene\": {\"lanes\": 2.5}"), "t.json"),
                            "t.json: scene.lanes: expected an integer");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(with(", \"scene\": {\"lane_widht\": 3}"), "t.json"),
                            "scene.lane_widht: unknown key");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(with(", \"label_range\": \"far\""), "t.json"),
                            "label_range: expected a number");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(with(", \"scene\": {\"intersection_angle_deg\": [20, 90]}"), "t.json"),
                            "t.json: scene.intersection_angle_deg: expected [min, max] in degrees with 30 <= min <= max <= 150");
  EXPECT_EQ(sim::parse_domain_config(with(", \"scene\": {\"intersection_angle_deg\": [60, 120]}"), "t.json")
                .scene.intersection_angle_deg[1],
            120);
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(with(", \"scene\": {\"building_height\": [2, 10]}"), "t.json"),
                            "t.json: scene.building_height: expected [min, max] in m with 2 < min <= max <= 200");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(with(", \"rain\": {\"noise_k\": -1}"), "t.json"),
                            "t.json: rain.noise_k: expected a number in [0, 1], got -1");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config("{\"name\": \"t\"", "t.json"), "t.json: invalid JSON");
  STAL3D_EXPECT_THROWS_WITH(sim::load_domain_config("/nonexistent/d.json"), "cannot open domain preset");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(with(", \"_base_\": \"kitti_like.json\""), "t.json"),
                            "t.json: _base_ can only be resolved from a preset file");
}

// Body types: read by name with their weights for Car; refused for other classes, unknown names
// and an all-zero mix, naming the key; the urban preset carries its mix through its _base_.
TEST(SimConfig, CarBodyTypes) {
  auto car_with = [](const std::string& extra) {
    std::string s = with("");
    const std::string height = "\"height\": {\"mean\": 1.5, \"std\": 0.1}";
    s.insert(s.find(height) + height.size(), extra);
    return s;
  };
  const sim::DomainConfig c =
      sim::parse_domain_config(car_with(", \"shapes\": {\"sedan\": 2, \"pickup\": 0.5}"), "t.json");
  ASSERT_EQ(c.classes[0].shapes.size(), 2u);
  // In the order of the names (the JSON object's), so a preset's draws do not depend on its layout.
  EXPECT_EQ(c.classes[0].shapes[0], std::make_pair(sim::CarShape::kPickup, 0.5));
  EXPECT_EQ(c.classes[0].shapes[1], std::make_pair(sim::CarShape::kSedan, 2.0));
  EXPECT_TRUE(sim::parse_domain_config(with(""), "t.json").classes[0].shapes.empty());
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(car_with(", \"shapes\": {\"limo\": 1}"), "t.json"),
                            "classes.Car.shapes.limo: unknown body type (expected one of classic, sedan, hatchback");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(car_with(", \"shapes\": {\"van\": 0}"), "t.json"),
                            "classes.Car.shapes: expected {body type: weight} with a positive total weight");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(car_with(", \"shapes\": {\"van\": -1}"), "t.json"),
                            "classes.Car.shapes.van: expected a number in [0, 1000], got -1");
  std::string ped = with("");
  ped.replace(ped.find("\"Car\""), 5, "\"Pedestrian\"");
  const std::string height = "\"height\": {\"mean\": 1.5, \"std\": 0.1}";
  ped.insert(ped.find(height) + height.size(), ", \"shapes\": {\"van\": 1}");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(ped, "t.json"), "classes.Pedestrian.shapes: body types are for Car only");
  EXPECT_EQ(sim::parse_domain_config(car_with(", \"open_door_prob\": 0.25"), "t.json").classes[0].open_door_prob, 0.25);
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(car_with(", \"open_door_prob\": 1.5"), "t.json"),
                            "classes.Car.open_door_prob: expected a number in [0, 1], got 1.5");
  std::string ped_door = ped;
  ped_door.replace(ped_door.find("\"shapes\": {\"van\": 1}"), 20, "\"open_door_prob\": 0.1");
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(ped_door, "t.json"),
                            "classes.Pedestrian.open_door_prob: open doors are for Car only");
  const auto speed = sim::parse_domain_config(car_with(", \"speed\": [2, 14]"), "t.json").classes[0].speed;
  EXPECT_EQ(speed[0], 2);
  EXPECT_EQ(speed[1], 14);
  EXPECT_FALSE(sim::parse_domain_config(with(""), "t.json").classes[0].travels());
  STAL3D_EXPECT_THROWS_WITH(sim::parse_domain_config(car_with(", \"speed\": [14, 2]"), "t.json"),
                            "classes.Car.speed: expected [min, max] in m/s with 0 <= min <= max <= 60");
  const sim::DomainConfig urban = preset("kitti_like_urban");
  for (const auto& cls : urban.classes) {
    EXPECT_TRUE(cls.travels()) << cls.name;
    EXPECT_GT(cls.per_frame, 0) << cls.name << ": _base_ keeps the class's other keys beside its speed";
  }
  for (const auto& cls : urban.classes)
    if (cls.name == "Car") {
      EXPECT_GE(cls.shapes.size(), 4u);
      EXPECT_GT(cls.length.mean, 3) << "_base_ keeps the size statistics";
    }
  for (const auto& cls : preset("kitti_like").classes) {
    EXPECT_TRUE(cls.shapes.empty()) << cls.name;
    EXPECT_FALSE(cls.travels()) << cls.name;
  }
}

}  // namespace stal3d::test
