// Layered experiment configs: `_base_` inheritance, `--set` overrides and the strict typed parse.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "stal3d/config/config_loader.h"
#include "stal3d/config/experiment_config.h"
#include "stal3d/ops/cpu_features.h"
#include "support.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

// The shipped configs name their files relative to the repository: the test runs from there and
// the working directory comes back however the test ends.
struct InSourceDir {
  fs::path saved = fs::current_path();
  InSourceDir() { fs::current_path(STAL3D_SOURCE_DIR); }
  ~InSourceDir() { fs::current_path(saved); }
};

class ConfigFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("stal3d_cfg_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
    return p.string();
  }
  fs::path dir_;
};

TEST_F(ConfigFiles, BaseInheritanceMergesObjectsAndReplacesArrays) {
  write("a.json", R"({"x": {"p": 1, "q": [1, 2]}, "y": "a"})");
  write("sub/b.json", R"({"_base_": "../a.json", "x": {"q": [3]}, "z": 2})");
  const std::string c = write("c.json", R"({"_base_": "sub/b.json", "x": {"p": 5, "r": {"_delete_": true, "k": 1}}})");
  const nlohmann::json j = config::load_layered_json(c);
  EXPECT_EQ(j, nlohmann::json::parse(R"({"x": {"p": 5, "q": [3], "r": {"k": 1}}, "y": "a", "z": 2})"));
  EXPECT_FALSE(j.contains("_base_"));
}

TEST_F(ConfigFiles, BaseCyclesAndMissingBasesAreErrors) {
  write("a.json", R"({"_base_": "b.json"})");
  const std::string b = write("b.json", R"({"_base_": "a.json"})");
  STAL3D_EXPECT_THROWS_WITH(config::load_layered_json(b), "cycle");
  const std::string m = write("m.json", R"({"_base_": "nowhere.json"})");
  STAL3D_EXPECT_THROWS_WITH(config::load_layered_json(m), "nowhere.json does not exist");
}

TEST(ConfigOverrides, ValuesParseAsJsonOrStayStrings) {
  nlohmann::json j = nlohmann::json::parse(R"({"a": {"b": 1, "list": [{"k": 0}, {"k": 1}]}})");
  config::apply_overrides(j, {"a.b=2.5", "a.c=hello", "a.list[1].k=[1,2]", "d.e=true", "a.s=\"007\""});
  EXPECT_EQ(j["a"]["b"], 2.5);
  EXPECT_EQ(j["a"]["c"], "hello");
  EXPECT_EQ(j["a"]["list"][1]["k"], nlohmann::json::parse("[1,2]"));
  EXPECT_EQ(j["d"]["e"], true);
  EXPECT_EQ(j["a"]["s"], "007");
  STAL3D_EXPECT_THROWS_WITH(config::apply_override(j, "a.list[5].k=1"), "no element 5");
  STAL3D_EXPECT_THROWS_WITH(config::apply_override(j, "a.b.c=1"), "not an object");
  STAL3D_EXPECT_THROWS_WITH(config::apply_override(j, "novalue"), "expected key.sub=value");
}

// Every experiment under configs/experiments parses (paths relative to the repository root).
TEST(ExperimentConfigs, EveryShippedExperimentParses) {
  const InSourceDir in_source;
  int64_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator("configs/experiments")) {
    if (e.path().extension() != ".json" || e.path().string().find("/base/") != std::string::npos ||
        e.path().string().find("paper/tasks/") != std::string::npos)  // overlays, below
      continue;
    SCOPED_TRACE(e.path().string());
    EXPECT_NO_THROW({
      const config::ExperimentConfig c = config::load_experiment_config(e.path().string());
      EXPECT_FALSE(c.name.empty());
    });
    ++n;
  }
  EXPECT_GE(n, 10);
}

TEST(ExperimentConfigs, StalThreeDHasTheSfmAndAdversarialBlocksAndTheirDefaults) {
  const InSourceDir in_source;
  const config::ExperimentConfig c = config::load_experiment_config("configs/experiments/stal3d.json");
  EXPECT_EQ(c.name, "stal3d");
  EXPECT_TRUE(c.adapt.enabled);
  EXPECT_DOUBLE_EQ(c.adapt.optim.lr_max, 0.0015);  // the paper's self-training LR
  ASSERT_TRUE(c.adapt.adversarial.has_value());
  // Typed when loaded, for the model's BEV map (the channels the built detector has).
  EXPECT_EQ(c.adapt.adversarial->alignment.classifier().in_channels(),
            nn::SecondIoU(c.model.model)->backbone_2d->output_channels());
  ASSERT_TRUE(c.adapt.sfm.has_value());
  EXPECT_FALSE(c.adapt.sfm->target.cls);
  EXPECT_TRUE(c.adapt.sfm->target.size_filter);
  EXPECT_EQ(c.source.dataset.class_names, (std::vector<std::string>{"Car", "Pedestrian", "Cyclist"}));
  EXPECT_EQ(c.pretrain.epochs, 0);
  EXPECT_TRUE(c.adapt.pseudo_label.memory_voting);
}

// The adapt block's adversarial and SFM parts are checked when the config is loaded, before any
// data is read or weights are built, naming the file and the key path.
TEST(ExperimentConfigs, AdversarialAndSfmBlocksAreCheckedAtLoadTime) {
  const InSourceDir in_source;
  const std::string path = "configs/experiments/stal3d.json";
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(path, {"adapt.adversarial.topk=1.5"}),
                            "adapt.adversarial");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(path, {"adapt.adversarial.bogus=1"}), "bogus");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(path, {"adapt.sfm.target.size=true"}), "adapt.sfm.target");
}

TEST(ExperimentConfigs, ErrorsNameTheFileAndTheKey) {
  const InSourceDir in_source;
  const std::string f = "configs/experiments/stal3d.json";
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.epoch=3"}), "adapt.epoch");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.epochs=three"}), "adapt.epochs");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"model=configs/models/missing.json"}),
                            "configs/models/missing.json does not exist");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.pseudo_label.pos_thresh=[0.1]",
                                                               "adapt.pseudo_label.neg_thresh=[0.3]"}),
                            "neg_thresh <= pos_thresh");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"source.set.class_names=Car"}), "class_names");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config("configs/experiments/nope.json"), "does not exist");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.accumulate_steps=0"}),
                            "adapt.accumulate_steps: must be >= 1, got 0");
  EXPECT_EQ(config::load_experiment_config(f, {"pretrain.accumulate_steps=4"}).pretrain.accumulate_steps, 4);
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"precision=fp16"}),
                            "stal3d.json: precision: expected \"fp32\" or \"bf16\", got \"fp16\"");
}

// `precision` is the run's, not the model file's: it reaches the model options, fp32 by default.
TEST(ExperimentConfigs, PrecisionReachesTheModelOptions) {
  const InSourceDir in_source;
  const std::string f = "configs/experiments/stal3d.json";
  EXPECT_EQ(config::load_experiment_config(f).model.model.precision(), nn::Precision::kFloat32);
  EXPECT_EQ(config::load_experiment_config(f, {"precision=fp32"}).model.model.precision(), nn::Precision::kFloat32);
  if (ops::cpu_has_avx512_bf16()) {
    EXPECT_EQ(config::load_experiment_config(f, {"precision=bf16"}).model.model.precision(), nn::Precision::kBFloat16);
  } else {
    STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"precision=bf16"}),
                              "stal3d.json: precision: precision bf16 needs a CPU with AVX512-BF16");
  }
}

// The data streams' seed is the seed unless given; a negative one is refused by name.
TEST(ExperimentConfigs, TheDataSeedDefaultsToTheSeedAndIsCheckedByName) {
  const InSourceDir in_source;
  const std::string f = "configs/experiments/stal3d.json";
  const config::ExperimentConfig plain = config::load_experiment_config(f, {"seed=5"});
  EXPECT_FALSE(plain.data_seed.has_value());
  EXPECT_EQ(plain.data_stream_seed(), 5u);
  const config::ExperimentConfig split = config::load_experiment_config(f, {"seed=5", "data_seed=9"});
  EXPECT_EQ(split.seed, 5u);
  EXPECT_EQ(split.data_stream_seed(), 9u);
  EXPECT_EQ(config::load_experiment_config(f, {"seed=5", "data_seed=0"}).data_stream_seed(), 0u);
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"data_seed=-1"}), "data_seed: expected an integer in [0,");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"data_seed=one"}), "data_seed");
}

// The paper benchmark's rows share one setting: the Stage-II schedule, optimizer and
// pseudo-label rule come from one base, ROS stays in Stage I, and every task overlay turns any row
// into that task.
TEST(ExperimentConfigs, PaperRowsShareOneSettingAndOverlaysSwapTheTask) {
  const InSourceDir in_source;
  auto has_ros = [](const config::ExperimentConfig& c) {
    for (const auto& a : c.source.dataset.augmentations.steps)
      if (std::holds_alternative<data::augment::ObjectScalingConfig>(a)) return true;
    return false;
  };
  const config::ExperimentConfig base = config::load_experiment_config("configs/experiments/paper/stal3d.json");
  int64_t stage2 = 0;
  for (const auto& e : fs::recursive_directory_iterator("configs/experiments/paper")) {
    const std::string path = e.path().string();
    if (e.path().extension() != ".json" || path.find("/base/") != std::string::npos ||
        path.find("/tasks/") != std::string::npos)
      continue;
    SCOPED_TRACE(path);
    const config::ExperimentConfig c = config::load_experiment_config(path);
    EXPECT_EQ(c.model_path, "configs/models/second_iou_bench.json");
    EXPECT_EQ(c.target.dataset.root, base.target.dataset.root);
    EXPECT_EQ(has_ros(c), c.name == "source_ros") << "ROS belongs to Stage I's source_ros only";
    if (!c.adapt.enabled) continue;
    ++stage2;
    EXPECT_EQ(c.pretrain.epochs, 0);
    EXPECT_EQ(c.adapt.epochs, base.adapt.epochs);
    EXPECT_EQ(c.adapt.batch_size * c.adapt.accumulate_steps, 16) << "the paper's total batch";
    EXPECT_DOUBLE_EQ(c.adapt.optim.lr_max, 0.0015);
    EXPECT_EQ(c.adapt.pseudo_label.threshold_rule, config::ThresholdRule::kQuantile);
    EXPECT_EQ(c.adapt.pseudo_label.pos_quantile, base.adapt.pseudo_label.pos_quantile);
    EXPECT_EQ(c.adapt.pseudo_label.neg_quantile, base.adapt.pseudo_label.neg_quantile);
    EXPECT_EQ(c.adapt.pseudo_label.interval, c.name == "st3d_pp" ? 4 : 2) << "ST3D++'s own interval";
  }
  EXPECT_EQ(stage2, 8 + 8 + 4);
  // Table 4's FRS k 0.20 is Table 3's ST + BS-AL setting under its own name: the same config once
  // the names and notes are set aside.
  nlohmann::json frs = config::load_layered_json("configs/experiments/paper/table4/frs_k020.json");
  nlohmann::json st_bsal = config::load_layered_json("configs/experiments/paper/st_bsal.json");
  for (auto* j : {&frs, &st_bsal})
    for (const char* key : {"name", "_about", "_base_", "_sources"}) j->erase(key);
  EXPECT_EQ(frs, st_bsal);
  const config::ExperimentConfig ros = config::load_experiment_config("configs/experiments/paper/source_ros.json");
  const auto& ros_step = std::get<data::augment::ObjectScalingConfig>(ros.source.dataset.augmentations.steps.at(0));
  EXPECT_EQ(ros_step.scale.lo, 0.70) << "ST3D's W->K ROS range";
  EXPECT_EQ(ros_step.scale.hi, 0.95);
  const config::ExperimentConfig st = config::load_experiment_config("configs/experiments/paper/st.json");
  EXPECT_FALSE(st.adapt.source.use) << "ST trains on the target only";

  // Overlays: the task's data over any row; --set still wins.
  const config::ExperimentConfig n2k = config::load_experiment_config(
      "configs/experiments/paper/stal3d.json", {"target.max_val_frames=7"},
      {"configs/experiments/paper/tasks/nuscenes_to_kitti.json"});
  EXPECT_EQ(n2k.source.dataset.name, "nuscenes_like");
  EXPECT_EQ(n2k.source.dataset.root, "data/paper/sim_nuscenes");
  EXPECT_EQ(n2k.source.dataset.class_names, base.source.dataset.class_names) << "the row's class list survives";
  EXPECT_EQ(n2k.target.max_val_frames, 7);
  EXPECT_TRUE(n2k.adapt.sfm.has_value());
  int64_t overlays = 0;
  for (const auto& e : fs::directory_iterator("configs/experiments/paper/tasks")) {
    SCOPED_TRACE(e.path().string());
    EXPECT_NO_THROW(config::load_experiment_config("configs/experiments/paper/st3d_pp.json", {}, {e.path().string()}));
    ++overlays;
  }
  EXPECT_EQ(overlays, 6);
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config("configs/experiments/paper/st.json", {}, {"nope.json"}),
                            "nope.json");
}

TEST(ExperimentConfigs, ThresholdRuleAndEvalEvery) {
  const InSourceDir in_source;
  const std::string f = "configs/experiments/stal3d.json";
  EXPECT_EQ(config::PseudoLabelConfig{}.threshold_rule, config::ThresholdRule::kFixed) << "the default";
  const config::ExperimentConfig lite = config::load_experiment_config(f);
  EXPECT_EQ(lite.adapt.pseudo_label.threshold_rule, config::ThresholdRule::kQuantile) << "the lite demo's rule";
  EXPECT_EQ(lite.adapt.eval_every, 0);
  EXPECT_EQ(config::load_experiment_config(f, {"adapt.pseudo_label.threshold_rule=fixed"}).adapt.pseudo_label.threshold_rule,
            config::ThresholdRule::kFixed);
  const config::ExperimentConfig q = config::load_experiment_config(
      f, {"adapt.pseudo_label.threshold_rule=quantile", "adapt.pseudo_label.pos_quantile=[0.8,0.6,0.6]",
          "adapt.pseudo_label.neg_quantile=[0.4,0.2,0.2]", "adapt.pseudo_label.quantile_from=first_round",
          "adapt.eval_every=3"});
  EXPECT_EQ(q.adapt.pseudo_label.threshold_rule, config::ThresholdRule::kQuantile);
  EXPECT_EQ(q.adapt.pseudo_label.pos_quantile, (std::vector<double>{0.8, 0.6, 0.6}));
  EXPECT_FALSE(q.adapt.pseudo_label.quantile_each_round);
  EXPECT_EQ(q.adapt.eval_every, 3);
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.pseudo_label.threshold_rule=adaptive"}),
                            "adapt.pseudo_label.threshold_rule: expected fixed, quantile or source_precision, got "
                            "'adaptive'");
  const config::ExperimentConfig sp = config::load_experiment_config(
      f, {"adapt.pseudo_label.threshold_rule=source_precision", "adapt.pseudo_label.pos_precision=[0.9]",
          "adapt.pseudo_label.neg_precision=[0.6]"});
  EXPECT_EQ(sp.adapt.pseudo_label.threshold_rule, config::ThresholdRule::kSourcePrecision);
  EXPECT_EQ(sp.adapt.pseudo_label.pos_precision, (std::vector<double>{0.9}));
  EXPECT_EQ(sp.adapt.pseudo_label.neg_precision, (std::vector<double>{0.6}));
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.pseudo_label.neg_precision=[0]"}),
                            "need 0 < neg_precision <= pos_precision <= 1, got 0 and 0.8");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.pseudo_label.pos_precision=[0.9,0.8]"}),
                            "pos_precision and neg_precision need the same number");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.pseudo_label.calibration_iou=[1.5]"}),
                            "adapt.pseudo_label.calibration_iou: values must be in (0, 1], got 1.5");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.pseudo_label.quantile_from=last"}),
                            "quantile_from: expected each_round or first_round");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.pseudo_label.pos_quantile=[0.2]",
                                                               "adapt.pseudo_label.neg_quantile=[0.5]"}),
                            "need 0 <= neg_quantile <= pos_quantile <= 1, got 0.5 and 0.2");
  STAL3D_EXPECT_THROWS_WITH(config::load_experiment_config(f, {"adapt.eval_every=-1"}),
                            "adapt.eval_every: must be >= 0, got -1");
}

}  // namespace
}  // namespace stal3d::test
