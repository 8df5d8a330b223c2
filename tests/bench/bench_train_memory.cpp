// The `memory` benchmark group, training half: resident memory over a 2,000-step lite
// Stage I on simulated frames (batches of 2, a checkpoint every epoch, as a real run writes them).
// The trainer logs the resident set with every step (`mem/rss_mb`); the figure compares step 200
// (allocator pools, LibTorch's caches and the loader's prefetch window filled) with the last step.

#include <unistd.h>

#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>

#include "bench_groups.h"
#include "bench_util.h"
#include "stal3d/config/experiment_config.h"
#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/simulator.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/trainer.h"

namespace stal3d::bench {

void bench_train_memory(Report& report) {
  namespace fs = std::filesystem;
  const std::string src = STAL3D_SOURCE_DIR;
  const fs::path root = fs::temp_directory_path() / ("stal3d_bench_train_memory_" + std::to_string(::getpid()));
  fs::remove_all(root);
  for (const auto& [domain, seed] : {std::pair<std::string, uint64_t>{"waymo_like", 21}, {"kitti_like", 22}}) {
    sim::SimulateOptions o;
    o.frames = 20;
    o.out_dir = (root / domain).string();
    o.seed = seed;
    o.threads = 2;
    sim::simulate_dataset(sim::load_domain_config(src + "/configs/domains/" + domain + ".json"), o);
  }
  // 16 source train frames in batches of 2: 8 steps an epoch, 250 epochs.
  const int64_t steps = 2000, warmup = 200;
  const config::ExperimentConfig cfg = config::load_experiment_config(
      src + "/configs/experiments/source_only.json",
      {"model=" + src + "/configs/models/second_iou_lite.json", "source.dataset=" + src + "/configs/datasets/waymo_like.json",
       "target.dataset=" + src + "/configs/datasets/kitti_like.json", "source.set.root=" + (root / "waymo_like").string(),
       "target.set.root=" + (root / "kitti_like").string(), "source.max_train_frames=16", "target.max_val_frames=4",
       "pretrain.batch_size=2", "pretrain.epochs=" + std::to_string(steps / 8), "log_every=100000"});
  trainers::TrainerOptions t;
  t.output_dir = (root / "run").string();
  t.progress = false;
  {
    // The trainer's epoch lines would bury the BENCH lines: this run prints nothing.
    std::ostringstream quiet;
    std::streambuf* const saved = std::cout.rdbuf(quiet.rdbuf());
    try {
      trainers::Trainer(cfg, t).run();
    } catch (...) {
      std::cout.rdbuf(saved);
      throw;
    }
    std::cout.rdbuf(saved);
  }
  double at_warmup = 0, at_end = 0;
  int64_t last = 0;
  for (const nlohmann::json& r : trainers::read_metrics(t.output_dir + "/metrics.jsonl")) {
    if (r.value("kind", "") != "step") continue;
    const int64_t step = r.value("step", int64_t{0});
    if (step == warmup) at_warmup = r.value("mem/rss_mb", 0.0);
    if (step > last) last = step, at_end = r.value("mem/rss_mb", 0.0);
  }
  std::cerr << "# memory: lite training, " << last << " steps: resident " << at_warmup << " MB at step " << warmup
            << ", " << at_end << " MB at the end\n";
  fs::remove_all(root);
  // As the inference figure: warm-up size / final size, so at most 5 % growth is >= 95.2 %.
  report.add("train_2000_steps_resident_warmup_over_end", at_end > 0 ? 100.0 * at_warmup / at_end : 0.0, "%",
             100.0 / 1.05);
}

}  // namespace stal3d::bench
