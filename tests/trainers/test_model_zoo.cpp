// The model zoo (models/lite/, scripts/model_zoo.sh): every shipped checkpoint rebuilds the lite
// detector from the file alone, names the experiment it came from, and finds the cars of simulated
// KITTI-like frames none of the zoo trained on (the tiny test domains use other seeds than the demo).

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "stal3d/config/experiment_config.h"
#include "stal3d/config/json_reader.h"
#include "stal3d/data/collate.h"
#include "stal3d/data/dataset.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/trainers/checkpoint/checkpoint_model.h"
#include "stal3d/trainers/evaluation/evaluate_model.h"
#include "support.h"
#include "trainers/trainer_test_data.h"

namespace stal3d::test {
namespace {

const char* const kZoo[] = {"source_only", "source_ros", "oracle", "st", "st_bsal", "stal3d"};

// Share of the ground-truth cars that a detection with score >= 0.3 covers at BEV IoU >= 0.5.
double car_recall(trainers::CheckpointModel& m, const std::shared_ptr<data::Dataset>& frames,
                  const config::ModelConfig& model_config) {
  int64_t cars = 0, found = 0;
  trainers::predict_dataset(m.model, frames, 2, data::voxel_grid(model_config, false),
                            [&](int64_t index, const nn::FramePredictions& p) {
                              const data::Frame f = frames->load(index);
                              const at::Tensor gt = f.gt_boxes.index({f.gt_classes == 1});
                              cars += gt.size(0);
                              const at::Tensor keep = at::logical_and(p.labels == 1, p.scores >= 0.3);
                              const at::Tensor det = p.boxes.index({keep});
                              if (gt.size(0) == 0 || det.size(0) == 0) return;
                              const at::Tensor iou = ops::boxes_iou_bev(gt.contiguous(), det.contiguous());
                              found += (std::get<0>(iou.max(1)) >= 0.5).sum().item<int64_t>();
                            });
  return cars > 0 ? static_cast<double>(found) / static_cast<double>(cars) : 0.0;
}

TEST(ModelZoo, EveryCheckpointRebuildsTheLiteDetectorAndFindsCars) {
  const std::string zoo = source_path("models/lite");
  ASSERT_TRUE(std::filesystem::is_directory(zoo)) << zoo << " is missing: scripts/model_zoo.sh makes it";
  const nlohmann::json lite = config::load_json_file(source_path("configs/models/second_iou_lite.json"));
  const config::ExperimentConfig cfg = config::load_experiment_config(
      source_path("configs/experiments/stal3d.json"), tiny_overrides());
  std::shared_ptr<data::Dataset> frames = data::make_dataset(cfg.target.dataset, cfg.target.val_split);
  ASSERT_GT(frames->size(), 0);
  for (const char* name : kZoo) {
    SCOPED_TRACE(name);
    const std::string path = zoo + "/" + name + ".pt";
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    trainers::CheckpointModel m = trainers::load_checkpoint_model(path);
    EXPECT_EQ(m.meta["model_config"], lite) << "the zoo is the lite model";
    EXPECT_EQ(m.meta["experiment"]["name"], name) << "the file names its experiment";
    EXPECT_EQ(m.meta["weights_only"], true) << "exported (no optimizer state)";
    EXPECT_LT(std::filesystem::file_size(path), 8u << 20) << "small enough to commit";
    const double recall = car_recall(m, frames, cfg.model);
    EXPECT_GE(recall, 0.5) << name << " finds " << recall * 100 << " % of the cars at BEV IoU 0.5";
  }
}

}  // namespace
}  // namespace stal3d::test
