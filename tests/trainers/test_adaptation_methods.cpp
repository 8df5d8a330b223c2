// The adaptation methods as Trainer parts: which entries an adapt block makes, and what each
// entry does at its hooks (DSNorm's checkpoint tensors and save-time swap, SFM's masks, the
// adversarial module only from the start of Stage II).
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "stal3d/config/experiment_config.h"
#include "stal3d/trainers/adaptation/adaptation_methods.h"
#include "stal3d/trainers/adaptation/dsnorm_method.h"
#include "stal3d/trainers/adaptation/sfm_method.h"
#include "trainer_test_data.h"

namespace stal3d::test {
namespace {

config::ExperimentConfig experiment(const std::string& name, std::vector<std::string> extra = {}) {
  std::vector<std::string> o = tiny_overrides();
  o.insert(o.end(), extra.begin(), extra.end());
  return config::load_experiment_config(source_path("configs/experiments/" + name + ".json"), o);
}

std::vector<std::string> names(const trainers::AdaptationMethods& methods) {
  std::vector<std::string> n;
  for (const auto& m : methods) n.push_back(m->name());
  return n;
}

// STAL3D's experiment, a detector of its model and the methods its adapt block makes.
struct Stal3dRun {
  config::ExperimentConfig cfg = experiment("stal3d");
  nn::SecondIoU model{cfg.model.model};
  nn::Detector detector = nn::as_detector(model);
  nn::LossComposer losses{cfg.model.loss_weights};
  trainers::AdaptationMethods methods = trainers::make_adaptation_methods(cfg.adapt);
};

TEST(AdaptationMethods, TheAdaptBlockDecidesTheEntriesInAFixedOrder) {
  const config::ExperimentConfig stal3d = experiment("stal3d");
  EXPECT_EQ(names(trainers::make_adaptation_methods(stal3d.adapt)), (std::vector<std::string>{"adversarial", "sfm"}));
  EXPECT_EQ(names(trainers::make_adaptation_methods(experiment("st3d_pp").adapt)), (std::vector<std::string>{"dsnorm"}));
  EXPECT_TRUE(trainers::make_adaptation_methods(experiment("source_only").adapt).empty());
  EXPECT_TRUE(
      trainers::make_adaptation_methods(experiment("stal3d", {"adapt.enabled=false", "pretrain.epochs=1"}).adapt).empty());
  EXPECT_EQ(names(trainers::make_adaptation_methods(experiment("stal3d", {"adapt.dsnorm=true"}).adapt)),
            (std::vector<std::string>{"adversarial", "dsnorm", "sfm"}));
}

TEST(AdaptationMethods, TheAdversarialEntryTrainsWithTheDetectorButAlignsOnlyInStageTwo) {
  Stal3dRun run;
  nn::SecondIoU& model = run.model;
  trainers::AdaptationMethod& adv = *run.methods.at(0);
  ASSERT_EQ(adv.name(), "adversarial");
  EXPECT_FALSE(adv.parameters().empty());
  ASSERT_NE(adv.module(), nullptr);
  EXPECT_EQ(adv.module()->parameters().size(), adv.parameters().size());
  // A BEV map and class map of the model's shapes, half of the batch from the target.
  const int64_t c = model->backbone_2d->output_channels(), a = model->dense_head->num_anchors_per_location();
  nn::Batch batch;
  batch.is_target = at::tensor({0, 1}).to(at::kBool);
  nn::DetectorOutput out;
  out.spatial_features_2d = at::randn({2, c, 6, 6}, at::requires_grad());
  out.cls_map = at::randn({2, a * model->dense_head->num_class(), 6, 6});
  out.anchors = model->dense_head->anchors;
  const trainers::DomainPass pass{batch, out, true, 0.5};
  EXPECT_FALSE(adv.loss(pass).loss.defined()) << "Stage I: no alignment";
  adv.start_adaptation(run.detector, run.losses);
  const at::Tensor one = at::ones({});
  EXPECT_DOUBLE_EQ(run.losses.weigh_method("adversarial", one).item<double>(), run.cfg.adapt.adversarial->loss_weight)
      << "lambda_5 goes to the loss composer";
  const trainers::MethodLoss l = adv.loss(pass);
  ASSERT_TRUE(l.loss.defined());
  EXPECT_TRUE(l.loss.requires_grad());
  EXPECT_EQ(l.loss_name, "adv") << "logged by the Trainer as weighed, beside the detection terms";
  EXPECT_EQ(l.logged.count("adv"), 0u);
  EXPECT_GE(l.logged.at("domain_acc"), 0.0);
  EXPECT_LE(l.logged.at("domain_acc"), 1.0);
}

TEST(AdaptationMethods, DsNormKeepsBothDomainsInTheCheckpointAndSavesTheTargetStatistics) {
  const config::ExperimentConfig cfg = experiment("st3d_pp");
  nn::SecondIoU model(cfg.model.model);
  nn::Detector detector = nn::as_detector(model);
  nn::LossComposer losses(cfg.model.loss_weights);
  trainers::DsNormMethod dsnorm;
  EXPECT_TRUE(dsnorm.checkpoint_tensors().empty()) << "nothing before Stage II";
  dsnorm.set_domain(true);  // a no-op before the start
  dsnorm.start_adaptation(detector, losses);
  at::Tensor live;
  for (const auto& b : model->named_buffers()) {
    if (b.key().find("running_mean") != std::string::npos) {
      live = b.value();
      break;
    }
  }
  ASSERT_TRUE(live.defined());
  const at::Tensor source_values = live.clone() + 1, target_values = live.clone() - 1;
  dsnorm.set_domain(false);
  live.copy_(source_values);
  dsnorm.set_domain(true);
  live.copy_(target_values);
  dsnorm.set_domain(false);
  EXPECT_TRUE(at::equal(live, source_values));
  const std::map<std::string, at::Tensor> saved = dsnorm.checkpoint_tensors();
  int64_t source_keys = 0, target_keys = 0;
  for (const auto& [k, v] : saved) {
    source_keys += k.rfind("dsnorm_source/", 0) == 0;
    target_keys += k.rfind("dsnorm_target/", 0) == 0;
  }
  EXPECT_GT(source_keys, 0);
  EXPECT_EQ(source_keys, target_keys);
  EXPECT_EQ(source_keys + target_keys, static_cast<int64_t>(saved.size()));
  // Around a save the model's buffers hold the target statistics, then the live domain's again.
  dsnorm.before_save();
  EXPECT_TRUE(at::equal(live, target_values));
  dsnorm.after_save();
  EXPECT_TRUE(at::equal(live, source_values));
  // A resumed run gets both sets back.
  trainers::DsNormMethod resumed;
  nn::Detector fresh = nn::as_detector(nn::SecondIoU(cfg.model.model));
  resumed.start_adaptation(fresh, losses);
  resumed.restore_tensors(saved);
  const std::map<std::string, at::Tensor> again = resumed.checkpoint_tensors();
  ASSERT_EQ(again.size(), saved.size());
  for (const auto& [k, v] : saved) EXPECT_TRUE(at::equal(again.at(k), v)) << k;
}

TEST(AdaptationMethods, SfmSetsTheLossMasksWhenStageTwoStarts) {
  Stal3dRun run;
  trainers::AdaptationMethod& sfm = *run.methods.at(1);
  ASSERT_EQ(sfm.name(), "sfm");
  nn::LossComposer& losses = run.losses;
  EXPECT_EQ(losses.domain(true).code_mask, (nn::CodeWeights{1, 1, 1, 1, 1, 1, 1})) << "Stage I keeps every term";
  EXPECT_TRUE(losses.domain(true).cls_on);
  const nn::SecondIoUOptions before = run.model->options;
  sfm.start_adaptation(run.detector, losses);
  EXPECT_EQ(losses.domain(false).code_mask, nn::scale_filtered_code_weights());
  EXPECT_EQ(losses.domain(true).code_mask, nn::scale_filtered_code_weights());
  EXPECT_TRUE(losses.domain(false).cls_on);
  EXPECT_FALSE(losses.domain(true).cls_on) << "the paper's STAL3D: no classification loss on the target";
  EXPECT_EQ(run.model->options.loss().focal_alpha, before.loss().focal_alpha) << "the detector is not touched";
}

}  // namespace
}  // namespace stal3d::test
