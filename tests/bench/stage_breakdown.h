#pragma once
// Where a detector's time goes: a few inference passes and training steps with the stage clocks
// on (nn::StageTimes), their per-stage means printed as "# detector <what>, ...: <stages>". The
// medians the benchmarks report come from separate runs without the clocks.

#include <ATen/ATen.h>
#include <torch/utils.h>

#include <chrono>
#include <iostream>
#include <memory>
#include <string>

#include "stal3d/modules/detectors/detector.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "stal3d/trainers/optim/one_cycle.h"

namespace stal3d::bench {

inline void print_stage_breakdown(nn::DetectorImpl& model, const nn::Batch& batch, const nn::LossComposer& losses,
                                  trainers::AdamOneCycle& opt, int64_t& step, const std::string& what, int runs = 3) {
  auto times = std::make_shared<nn::StageTimes>();
  model.stage_times = times;
  model.eval();
  for (int r = 0; r < runs; ++r) {
    torch::NoGradGuard no_grad;
    model.forward(batch);
  }
  std::cerr << "# detector " << what << ", inference: " << nn::StageTimes::format(times->forward, runs) << "\n";
  times->clear();
  model.train();
  double optimizer_s = 0;
  for (int r = 0; r < runs; ++r) {
    opt.zero_grad();
    const at::Tensor loss = losses.total(model.forward(batch).losses);
    times->begin_backward();
    loss.backward();
    times->end_backward("backbone_3d_and_compression");
    const auto t0 = std::chrono::steady_clock::now();
    opt.step(step++);
    optimizer_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  times->add(times->backward, "optimizer_step", optimizer_s);
  std::cerr << "# detector " << what << ", train step forward: " << nn::StageTimes::format(times->forward, runs) << "\n";
  std::cerr << "# detector " << what << ", train step backward + optimizer: "
            << nn::StageTimes::format(times->backward, runs) << "\n";
  model.stage_times = nullptr;
}

}  // namespace stal3d::bench
