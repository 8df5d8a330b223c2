// Every experiment under configs/experiments runs: two optimizer steps of its first stage on tiny
// simulated data (the datasets each config names, their roots pointed at the tiny folders).

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "stal3d/config/experiment_config.h"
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
  t.crash_after_steps = crash_after;
  return t;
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
  // The Stage-I weights the adaptation configs start from.
  std::vector<std::string> ros = tiny;
  ros.insert(ros.end(), {"pretrain.epochs=1", "pretrain.batch_size=2"});
  trainers::Trainer(config::load_experiment_config("configs/experiments/source_ros.json", ros), quiet(tmp + "/ros"))
      .run();
  const std::string init = tmp + "/ros/ckpt/pretrain_final.pt";

  int64_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator("configs/experiments")) {
    if (e.path().extension() != ".json" || e.path().string().find("/base/") != std::string::npos) continue;
    SCOPED_TRACE(e.path().string());
    std::vector<std::string> o = tiny;
    o.insert(o.end(), {"adapt.init_checkpoint=" + init, "pretrain.batch_size=2", "adapt.batch_size=2",
                       "adapt.pseudo_label.pos_thresh=[0.1]", "adapt.pseudo_label.neg_thresh=[0.05]"});
    // oracle trains on the target's labels: its source is the target's folder.
    if (e.path().stem() == "oracle") o.push_back("source.set.root=" + d.target);
    const std::string out = tmp + "/" + e.path().stem().string();
    try {
      trainers::Trainer(config::load_experiment_config(e.path().string(), o), quiet(out, 2)).run();
      ADD_FAILURE() << "the run ended before its second step";
    } catch (const trainers::SimulatedCrash&) {
      int64_t steps = 0;
      for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl")) {
        if (r["kind"] != "step") continue;
        ++steps;
        EXPECT_TRUE(std::isfinite(r["loss/total"].get<double>()));
      }
      EXPECT_EQ(steps, 2);
    } catch (const std::exception& ex) {
      ADD_FAILURE() << ex.what();
    }
    ++n;
  }
  fs::current_path(cwd);
  fs::remove_all(tmp);
  EXPECT_GE(n, 25);
}

}  // namespace
}  // namespace stal3d::test
