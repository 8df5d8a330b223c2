// The model zoo (models/lite/, scripts/model_zoo.sh): every shipped checkpoint rebuilds the lite
// detector from the file alone, names the experiment it came from, and finds the cars of simulated
// KITTI-like frames none of the zoo trained on (the tiny test domains use other seeds than the demo).

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <iostream>

#include "stal3d/config/experiment_config.h"
#include "stal3d/io/json_reader.h"
#include "stal3d/data/collate.h"
#include "stal3d/data/dataset.h"
#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/ops/cpu_features.h"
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
  trainers::predict_dataset(m.model, frames, 2, config::voxel_grid(model_config, false),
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
  const nlohmann::json lite = io::load_json_file(source_path("configs/models/second_iou_lite.json"));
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

// Share of the confident detections (score >= 0.3) in `a` that have a twin in `b`: same class,
// 3-D IoU >= 0.9.
struct Agreement {
  int64_t boxes = 0, twins = 0;
};
void count_twins(const nn::FramePredictions& a, const nn::FramePredictions& b, Agreement* agreement) {
  const at::Tensor keep = a.scores >= 0.3;
  const at::Tensor boxes = a.boxes.index({keep}).contiguous(), labels = a.labels.index({keep});
  agreement->boxes += boxes.size(0);
  if (boxes.size(0) == 0 || b.boxes.size(0) == 0) return;
  const at::Tensor iou = ops::boxes_iou_3d(boxes, b.boxes.contiguous());
  const at::Tensor same = labels.unsqueeze(1) == b.labels.unsqueeze(0);
  agreement->twins += (std::get<0>(at::where(same, iou, at::zeros_like(iou)).max(1)) >= 0.9).sum().item<int64_t>();
}

// The same FP32 checkpoints evaluated in bf16 and in fp32 (bf16 is to keep AP_3D Car moderate within
// 0.5). The boxes must agree one by one; the AP is a coarse figure on a small set (one box crossing
// IoU 0.7 moves AP_3D by a point on 60 frames, and one zoo model moved 3 points here while it moved
// 0.2 on the 200 frames of results/precision_bf16.md), so the median over the six zoo checkpoints
// is held to 0.5 and no single one may lose more than 4 (a broken BF16 path loses tens).
TEST(ModelZoo, Bf16EvaluationKeepsTheFp32BoxesAndAp) {
  if (!ops::cpu_has_avx512_bf16()) GTEST_SKIP() << "bf16 needs AVX512-BF16 (this CPU: " << ops::cpu_feature_summary() << ")";
  // 60 frames of their own (seed 21; the zoo trained on seeds 1 and 2).
  const std::string root = tiny_domains().root + "/kitti_like_60";
  if (!std::filesystem::exists(root + "/ImageSets")) {
    sim::SimulateOptions so;
    so.frames = 60;
    so.out_dir = root;
    so.seed = 21;
    so.threads = 2;
    sim::simulate_dataset(sim::load_domain_config(source_path("configs/domains/kitti_like.json")), so);
  }
  std::vector<std::string> overrides = tiny_overrides();
  overrides.push_back("target.set.root=" + root);
  overrides.push_back("target.max_val_frames=60");
  const config::ExperimentConfig cfg =
      config::load_experiment_config(source_path("configs/experiments/stal3d.json"), overrides);
  std::shared_ptr<data::Dataset> frames = data::make_dataset(cfg.target.dataset, cfg.target.val_split);
  trainers::EvaluateOptions eo;
  eo.classes = {"Car"};
  eo.voxels = config::voxel_grid(cfg.model, false);
  eo.show_progress = false;
  std::vector<double> deltas;
  for (const char* name : kZoo) {
    SCOPED_TRACE(name);
    double ap[2] = {0, 0};
    std::vector<nn::FramePredictions> predictions[2];
    for (nn::Precision p : {nn::Precision::kFloat32, nn::Precision::kBFloat16}) {
      const int i = p == nn::Precision::kBFloat16;
      trainers::CheckpointModel m = trainers::load_checkpoint_model(source_path("models/lite/") + name + ".pt", p);
      const auto* second_iou = dynamic_cast<const nn::SecondIoUImpl*>(m.model.get());
      ASSERT_NE(second_iou, nullptr);
      EXPECT_EQ(second_iou->options.precision(), p);
      ap[i] = trainers::evaluate_model(m.model, frames, eo).summary["Car"]["3d"].get<double>();
      trainers::predict_dataset(m.model, frames, 4, eo.voxels,
                                [&](int64_t, const nn::FramePredictions& f) { predictions[i].push_back(f); });
    }
    Agreement fp32_in_bf16, bf16_in_fp32;
    for (size_t f = 0; f < predictions[0].size(); ++f) {
      count_twins(predictions[0][f], predictions[1][f], &fp32_in_bf16);
      count_twins(predictions[1][f], predictions[0][f], &bf16_in_fp32);
    }
    std::cout << "[          ] " << name << ": AP_3D Car fp32 " << ap[0] << ", bf16 " << ap[1] << "; "
              << fp32_in_bf16.twins << " of " << fp32_in_bf16.boxes << " confident fp32 boxes have a bf16 twin\n";
    ASSERT_GT(fp32_in_bf16.boxes, 20);
    EXPECT_GE(fp32_in_bf16.twins, 0.95 * static_cast<double>(fp32_in_bf16.boxes));
    EXPECT_GE(bf16_in_fp32.twins, 0.95 * static_cast<double>(bf16_in_fp32.boxes));
    EXPECT_GT(ap[0], 5) << "a figure to compare (" << frames->size() << " frames)";
    EXPECT_NEAR(ap[1], ap[0], 4.0);
    deltas.push_back(ap[1] - ap[0]);
  }
  std::sort(deltas.begin(), deltas.end());
  const double median = (deltas[2] + deltas[3]) / 2;
  EXPECT_LT(std::abs(median), 0.5) << "median AP_3D bf16 - fp32 over the zoo: " << median;
}

}  // namespace
}  // namespace stal3d::test
