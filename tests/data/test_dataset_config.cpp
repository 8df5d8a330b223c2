// The shipped dataset configs parse, their augmentation lists validate, and the simulator domains
// end up on one ground height after shift_coor.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include <unistd.h>

#include "stal3d/io/json_reader.h"
#include "stal3d/data/augment/pipeline.h"
#include "stal3d/data/dataset.h"
#include "stal3d/data/dataset_config.h"
#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/simulator.h"
#include "support.h"

namespace stal3d::test {
namespace {

std::string config_path(const std::string& rel) { return std::string(STAL3D_SOURCE_DIR) + "/configs/" + rel; }

TEST(DatasetConfig, ShippedConfigsParseAndValidate) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(config_path("datasets"))) {
    if (e.path().extension() != ".json") continue;
    const auto cfg = data::load_dataset_config(e.path().string());
    EXPECT_EQ(cfg.format, "kitti") << e.path();
    EXPECT_EQ(cfg.point_cloud_range.size(), 6u);
    data::AugmentationPipeline p(cfg.augmentations, cfg.class_names);
    EXPECT_FALSE(p.empty()) << e.path();
    ++n;
  }
  EXPECT_EQ(n, 5);
}

TEST(DatasetConfig, SimulatedDomainsShareKittisGroundHeight) {
  double reference = NAN;
  for (const char* domain : {"kitti_like", "waymo_like", "nuscenes_like", "lyft_like"}) {
    const auto ds = data::load_dataset_config(config_path(std::string("datasets/") + domain + ".json"));
    const auto sim = io::load_json_file(config_path(std::string("domains/") + domain + ".json"));
    const double ground = sim.at("sensor").at("ground_z").get<double>() + ds.shift_coor[2];
    if (std::isnan(reference)) reference = ground;
    EXPECT_NEAR(ground, reference, 1e-9) << domain;
    EXPECT_EQ(ds.point_features, (std::vector<std::string>{"x", "y", "z"})) << domain;
  }
  EXPECT_NEAR(reference, -1.73, 1e-9);
}

TEST(DatasetConfig, SimulatedCarsStandOnTheSameGroundAfterTheShift) {
  // Two simulated frames per domain, read through the shipped configs: the median car bottom
  // (z - dz / 2) lies on z = -1.73 within the simulated ground's slope and roughness.
  for (const char* domain : {"kitti_like", "waymo_like", "nuscenes_like", "lyft_like"}) {
    const auto dir = std::filesystem::temp_directory_path() /
                     (std::string("stal3d_data_ground_") + domain + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    sim::SimulateOptions o;
    o.frames = 2;
    o.out_dir = dir.string();
    o.seed = 5;
    sim::simulate_dataset(sim::load_domain_config(config_path(std::string("domains/") + domain + ".json")), o);
    auto cfg = data::load_dataset_config(config_path(std::string("datasets/") + domain + ".json"));
    cfg.root = dir.string();
    std::vector<float> bottoms;
    for (const std::string split : {"train", "val"}) {
      if (std::filesystem::file_size(dir / "ImageSets" / (split + ".txt")) == 0) continue;
      const auto ds = data::make_dataset(cfg, split);
      for (int64_t i = 0; i < ds->size(); ++i) {
        const auto f = ds->load(i);
        for (int64_t k = 0; k < f.gt_boxes.size(0); ++k)
          bottoms.push_back(f.gt_boxes[k][2].item<float>() - f.gt_boxes[k][5].item<float>() / 2);
      }
    }
    ASSERT_GE(bottoms.size(), 3u) << domain;
    std::nth_element(bottoms.begin(), bottoms.begin() + bottoms.size() / 2, bottoms.end());
    EXPECT_NEAR(bottoms[bottoms.size() / 2], -1.73, 0.2) << domain;
    std::filesystem::remove_all(dir);
  }
}

TEST(DatasetConfig, DefaultsAndClassIds) {
  const auto cfg = data::parse_dataset_config(
      nlohmann::json::parse(R"({"format": "kitti", "root": "r", "class_names": ["Car", "Cyclist"],
                                "class_map": {"Van": "Car"}, "point_cloud_range": [0, -40, -3, 70.4, 40, 1]})"),
      "d.json");
  EXPECT_EQ(cfg.name, "d");
  EXPECT_EQ(cfg.point_features, (std::vector<std::string>{"x", "y", "z"}));
  EXPECT_EQ(cfg.class_id("Car", "f"), 1);
  EXPECT_EQ(cfg.class_id("Van", "f"), 1);
  EXPECT_EQ(cfg.class_id("Cyclist", "f"), 2);
  EXPECT_EQ(cfg.class_id("DontCare", "f"), 0);
  EXPECT_EQ(cfg.class_id("Pedestrian", "f"), 0);
  STAL3D_EXPECT_THROWS_WITH(cfg.class_id("car", "f:3"), "f:3: unknown class name 'car'");
  EXPECT_EQ(cfg.feature_columns(), (std::vector<int64_t>{0, 1, 2}));
}

}  // namespace
}  // namespace stal3d::test
