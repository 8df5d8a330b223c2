#include "stal3d/trainers/stage/epoch_loop.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "stal3d/common/resident_memory.h"

namespace stal3d::trainers {
namespace {

// Both domains' share of a term a detector may not have (undefined when neither has it).
at::Tensor sum_defined(const at::Tensor& a, const at::Tensor& b) {
  if (!a.defined()) return b;
  return b.defined() ? a + b : a;
}

// Step values that are measurements, not loss terms: logged under their own name, not summed.
bool is_diagnostic(const std::string& name) {
  return name.find("domain_acc") != std::string::npos || name.find("disparity") != std::string::npos;
}

void record_step(TrainingRun& r, StageRun& run, int64_t epoch, double lr, double grad_norm, StepTerms& terms) {
  double total = 0;
  for (const auto& [n, v] : terms) {
    if (!is_diagnostic(n)) total += v;
  }
  TORCH_CHECK(std::isfinite(grad_norm), "step ", r.run_step + 1, ": non-finite gradient norm ", grad_norm,
              "; stopping. The last good checkpoint is ", r.checkpoints->last_good());
  ++run.state.global_step;
  ++r.run_step;
  const double step_s = seconds_since(r.step_start);
  const bool clipped = run.grad_norm_clip > 0 && grad_norm > run.grad_norm_clip;
  nlohmann::json line = {{"kind", "step"}, {"stage", run.stage}, {"epoch", epoch},  {"step", r.run_step},
                         {"lr", lr},       {"grad_norm", grad_norm}, {"clipped", clipped},
                         {"loss/total", total}, {"time/step_s", step_s},
                         {"mem/rss_mb", resident_memory_mb()}};
  for (const auto& [n, v] : terms) (is_diagnostic(n) ? line[n] : line["loss/" + n]) = v;
  if (r.replicas.distributed()) {
    line["dist/allreduce_ms"] = r.replicas.last_allreduce().seconds * 1e3;
    line["dist/allreduce_bytes"] = r.replicas.last_allreduce().bytes;
  }
  r.append_metrics(line);
  terms["total"] = total;
  r.epoch_summary.add(terms, clipped);
  ++r.steps_this_process;
  if (r.opt.on_step) r.opt.on_step(r.steps_this_process);
}

void warn_empty_batches(TrainingRun& r, const std::string& stage, int64_t epoch) {
  if (r.empty_batches > 0)
    r.say("warning: " + stage + " epoch " + std::to_string(epoch + 1) + ": " + std::to_string(r.empty_batches) +
          " batches had no point inside the model's point_cloud_range (check the augmentations: a flip or "
          "rotation can move a front-only scene out of range)");
  r.empty_batches = 0;
}

void run_step(TrainingRun& r, StageRun& run, const EpochPlan& plan, int64_t epoch, ProgressBar& progress, int64_t i) {
  const double frac =
      static_cast<double>(run.state.global_step) / std::max<int64_t>(1, run.iters_per_epoch * run.epochs);
  r.step_start = std::chrono::steady_clock::now();
  run.optimizer->zero_grad();
  StepTerms terms;
  for (int64_t m = 0; m < plan.micro_batches; ++m)
    plan.micro_batch(epoch, r.replicas.micro_batch_generator(r.cfg.seed, r.run_step + 1, m), frac, terms);
  if (r.replicas.distributed()) r.replicas.average_gradients(r.trainable(), terms);
  const double lr = run.optimizer->schedule().lr(run.state.global_step);
  const double gnorm = run.optimizer->step(run.state.global_step);
  record_step(r, run, epoch, lr, gnorm, terms);
  progress.update(i + 1, plan.shown(terms, lr));
}

}  // namespace

void run_epochs(TrainingRun& r, StageRun& run, const EpochPlan& plan) {
  for (int64_t epoch = run.state.epoch; epoch < run.epochs; ++epoch) {
    plan.begin_epoch(epoch);
    std::unique_ptr<ProgressBar> progress = r.bar(run, epoch);
    for (int64_t i = 0; i < run.iters_per_epoch; ++i) run_step(r, run, plan, epoch, *progress, i);
    progress->finish();
    warn_empty_batches(r, run.stage, epoch);
    r.append_metrics(r.epoch_summary.take(run.stage, epoch + 1, r.run_step));
    run.state.epoch = epoch + 1;
    if (epoch + 1 != run.epochs && plan.evaluate_after(epoch + 1))
      r.evaluate(run.stage + "_epoch_" + std::to_string(epoch + 1), run.stage, epoch + 1);
    r.save_epoch(run);
  }
  r.save(run, run.stage + "_final.pt");
  r.say(run.stage + " done: " + std::to_string(run.state.global_step) + " steps");
}

void domain_pass(TrainingRun& r, const nn::Batch& batch, const PassPlan& plan, StepTerms& terms) {
  const bool target = batch.is_target.defined() && batch.is_target.any().item<bool>();
  r.set_domain(target);
  if (batch.voxels.size(0) == 0) ++r.empty_batches;
  const bool timed = static_cast<bool>(r.opt.on_pass_timed);
  if (timed) {
    if (!r.model->stage_times) r.model->stage_times = std::make_shared<nn::StageTimes>();
    r.model->stage_times->clear();
  }
  const nn::DetectorOutput out = r.model->forward(batch);
  at::Tensor loss = at::zeros({}, at::kFloat);
  if (plan.detection) {
    // A batch holds one domain; the other's terms are zero, so both are weighed.
    const nn::WeightedLosses s = r.losses.weigh(out.losses.source, false);
    const nn::WeightedLosses t = r.losses.weigh(out.losses.target, true);
    // A detector's further terms (PV-RCNN's point and refine) are logged only where it has them.
    const std::pair<const char*, at::Tensor> parts[] = {
        {"cls", s.cls + t.cls}, {"loc", s.loc + t.loc},   {"dir", s.dir + t.dir},
        {"iou", s.iou + t.iou}, {"point", sum_defined(s.point, t.point)}, {"refine", sum_defined(s.refine, t.refine)}};
    for (const auto& [name, weighted] : parts) {
      if (!weighted.defined()) continue;
      terms[plan.prefix + name] += weighted.item<double>() * plan.scale;
      loss = loss + weighted;
    }
  }
  if (plan.adapting) {
    const DomainPass pass{batch, out, target, plan.progress};
    for (const auto& m : r.methods) {
      const MethodLoss added = m->loss(pass);
      for (const auto& [name, value] : added.logged) terms[plan.prefix + name] += value * plan.scale;
      if (!added.loss.defined()) continue;
      const at::Tensor weighted = r.losses.weigh_method(m->name(), added.loss);
      if (!added.loss_name.empty()) terms[plan.prefix + added.loss_name] += weighted.item<double>() * plan.scale;
      loss = loss + weighted;
    }
  }
  for (const auto& [name, value] : terms) {
    if (name.rfind(plan.prefix, 0) == 0 && !std::isfinite(value)) {
      std::ostringstream m;
      m << "step " << r.run_step + 1 << ": non-finite loss term " << name << " = " << value << " (";
      for (const auto& [n, v] : terms) m << n << "=" << v << " ";
      m << "); stopping. The last good checkpoint is " << r.checkpoints->last_good();
      throw std::runtime_error(m.str());
    }
  }
  if (timed) r.model->stage_times->begin_backward();
  if (loss.requires_grad()) (plan.scale == 1.0 ? loss : loss * plan.scale).backward();
  if (timed) {
    r.model->stage_times->end_backward("backbone_3d_and_compression");
    r.opt.on_pass_timed(plan.prefix, *r.model->stage_times, batch.voxels.size(0));
  }
}

}  // namespace stal3d::trainers
