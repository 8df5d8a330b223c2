#pragma once
// The fault tests' `stal3d train` as a child process: the short STAL3D schedule (Stage I, then
// Stage II with two pseudo-label rounds) on the tiny test domains, and the weights it ends with.

#include <ATen/ATen.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "distributed/spawn.h"
#include "stal3d/config/experiment_config.h"
#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "trainers/trainer_test_data.h"

namespace stal3d::test {

inline std::string quote(const std::string& s) { return "'" + s + "'"; }

// One run into `out`, its output appended to `log` (default out.log); `exec` keeps the pid that of
// stal3d itself, so a SIGKILL reaches the trainer, not a shell.
inline pid_t start_train(const std::string& out, bool resume, std::string log = "") {
  if (log.empty()) log = out + ".log";
  std::string cmd = "cd " + quote(STAL3D_SOURCE_DIR) + " && exec " + quote(STAL3D_CLI) +
                    " --threads 1 train --no-progress --config configs/experiments/stal3d.json --output " + quote(out);
  for (const std::string& s : tiny_overrides()) cmd += " --set " + quote(s);
  for (const char* s : {"pretrain.epochs=1", "pretrain.batch_size=2", "adapt.epochs=2", "adapt.batch_size=2",
                        "adapt.pseudo_label.interval=1", "adapt.pseudo_label.threshold_rule=fixed",
                        "adapt.pseudo_label.pos_thresh=[0.1]", "adapt.pseudo_label.neg_thresh=[0.05]"})
    cmd += " --set " + quote(s);
  if (resume) cmd += " --resume";
  cmd += " >> " + quote(log) + " 2>&1";
  return spawn({"/bin/sh", "-c", cmd}, {});
}

// The detector's parameters and buffers in a checkpoint of that run.
inline std::vector<at::Tensor> weights(const std::string& ckpt) {
  nn::SecondIoU model(config::load_experiment_config(source_path("configs/experiments/stal3d.json"), tiny_overrides())
                          .model.model);
  trainers::load_model_weights(ckpt, *model);
  std::vector<at::Tensor> w;
  for (const auto& p : model->named_parameters()) w.push_back(p.value().clone());
  for (const auto& b : model->named_buffers()) w.push_back(b.value().clone());
  return w;
}

inline int64_t env_or(const char* name, int64_t fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoll(v) : fallback;
}

}  // namespace stal3d::test
