// Every experiment under configs/experiments runs: two optimizer steps of its first stage on tiny
// simulated data (the datasets each config names, their roots pointed at the tiny folders).

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "stal3d/config/experiment_config.h"
#include "stal3d/io/json_reader.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/trainer.h"
#include "support.h"
#include "trainers/trainer_test_data.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

trainers::TrainerOptions quiet(const std::string& out, int64_t crash_after = -1) {
  trainers::TrainerOptions t;
  t.output_dir = out;
  t.progress = false;
  t.on_step = trainers::crash_after_steps(crash_after);
  return t;
}

// Two optimizer steps of `config` (with `overlays`); returns the step records.
std::vector<nlohmann::json> two_steps(const std::string& config, const std::vector<std::string>& overrides,
                                      const std::vector<std::string>& overlays, const std::string& out) {
  std::vector<nlohmann::json> steps;
  try {
    trainers::Trainer(config::load_experiment_config(config, overrides, overlays), quiet(out, 2)).run();
    ADD_FAILURE() << "the run ended before its second step";
  } catch (const trainers::SimulatedCrash&) {
    for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl")) {
      if (r["kind"] != "step") continue;
      steps.push_back(r);
      EXPECT_TRUE(std::isfinite(r["loss/total"].get<double>()));
    }
    EXPECT_EQ(steps.size(), 2u);
  } catch (const std::exception& ex) {
    ADD_FAILURE() << ex.what();
  }
  return steps;
}

bool has_key_with_prefix(const nlohmann::json& record, const std::string& prefix) {
  for (const auto& item : record.items())
    if (item.key().rfind(prefix, 0) == 0) return true;
  return false;
}

TEST(ExperimentSmoke, EveryShippedExperimentRunsTwoSteps) {
  const TinyDomains& d = tiny_domains();
  const fs::path cwd = fs::current_path();
  fs::current_path(STAL3D_SOURCE_DIR);  // the configs' paths are relative to the repository root
  const std::string tmp = (fs::temp_directory_path() / ("stal3d_smoke_" + std::to_string(::getpid()))).string();
  fs::remove_all(tmp);
  const std::vector<std::string> tiny = {"source.set.root=" + d.source, "target.set.root=" + d.target,
                                         "source.max_train_frames=4", "target.max_train_frames=4",
                                         "target.max_val_frames=2", "log_every=1000"};
  // The Stage-I weights the adaptation configs start from: the lite model's for the demo configs,
  // the bench model's for the paper benchmark (configs/experiments/paper), the lite PV-RCNN's for
  // configs/experiments/pv_rcnn.
  std::vector<std::string> ros = tiny;
  ros.insert(ros.end(), {"pretrain.epochs=1", "pretrain.batch_size=2"});
  trainers::Trainer(config::load_experiment_config("configs/experiments/source_ros.json", ros), quiet(tmp + "/ros"))
      .run();
  trainers::Trainer(config::load_experiment_config("configs/experiments/paper/source_ros.json", ros),
                    quiet(tmp + "/paper_ros"))
      .run();
  trainers::Trainer(config::load_experiment_config("configs/experiments/pv_rcnn/source_ros.json", ros),
                    quiet(tmp + "/pv_rcnn_ros"))
      .run();

  auto overrides = [&](const fs::path& config) {
    const bool paper = config.string().find("/paper/") != std::string::npos;
    const bool pv_rcnn = config.string().find("/pv_rcnn/") != std::string::npos;
    const std::string init = paper ? "/paper_ros" : pv_rcnn ? "/pv_rcnn_ros" : "/ros";
    std::vector<std::string> o = tiny;
    o.insert(o.end(), {"adapt.init_checkpoint=" + tmp + init + "/ckpt/pretrain_final.pt",
                       "pretrain.batch_size=2", "adapt.batch_size=2", "adapt.accumulate_steps=1",
                       "adapt.pseudo_label.pos_thresh=[0.1]", "adapt.pseudo_label.neg_thresh=[0.05]"});
    // oracle trains on the target's labels: its source is the target's folder.
    if (config.stem() == "oracle") o.push_back("source.set.root=" + d.target);
    return o;
  };
  int64_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator("configs/experiments")) {
    const std::string path = e.path().string();
    // base/ files are not experiments; paper/tasks/ files are overlays (below).
    if (e.path().extension() != ".json" || path.find("/base/") != std::string::npos ||
        path.find("paper/tasks/") != std::string::npos)
      continue;
    SCOPED_TRACE(path);
    const std::string out = tmp + "/" + std::to_string(n) + "_" + e.path().stem().string();
    const std::vector<nlohmann::json> steps = two_steps(path, overrides(e.path()), {}, out);
    if (path == "configs/experiments/paper/st.json" && !steps.empty()) {
      // ST is self-training on the target only: no source batch, target detection terms.
      for (const nlohmann::json& r : steps) {
        EXPECT_FALSE(has_key_with_prefix(r, "loss/src/")) << r.dump();
        EXPECT_TRUE(has_key_with_prefix(r, "loss/tgt/")) << r.dump();
      }
    }
    if (path.find("experiments/pv_rcnn/") != std::string::npos && !steps.empty()) {
      // PV-RCNN's keypoint and refinement terms are trained (and logged) in every row.
      bool refine = false, point = false;
      for (const auto& item : steps[0].items()) {
        const std::string& k = item.key();
        refine |= k.size() >= 6 && k.compare(k.size() - 6, 6, "refine") == 0;
        point |= k.size() >= 5 && k.compare(k.size() - 5, 5, "point") == 0;
      }
      EXPECT_TRUE(refine && point) << steps[0].dump();
    }
    if (path == "configs/experiments/paper/st_source_label.json" && !steps.empty()) {
      EXPECT_TRUE(has_key_with_prefix(steps[0], "loss/src/")) << "the row with source labels trains on them";
    }
    ++n;
  }
  EXPECT_GE(n, 51);
  // Every task overlay over the STAL3D row (the overlays' roots point at the tiny folders).
  int64_t overlays = 0;
  for (const auto& e : fs::directory_iterator("configs/experiments/paper/tasks")) {
    SCOPED_TRACE(e.path().string());
    const std::string out = tmp + "/task_" + e.path().stem().string();
    two_steps("configs/experiments/paper/stal3d.json", overrides("configs/experiments/paper/stal3d.json"),
              {e.path().string()}, out);
    const nlohmann::json resolved = io::load_json_file(out + "/config.json");
    EXPECT_EQ(resolved["source"]["set"]["root"], d.source) << "--set applies after the overlay";
    EXPECT_NE(resolved["source"]["dataset"].get<std::string>().find(".json"), std::string::npos);
    ++overlays;
  }
  EXPECT_EQ(overlays, 6);
  fs::current_path(cwd);
  fs::remove_all(tmp);
}

}  // namespace
}  // namespace stal3d::test
