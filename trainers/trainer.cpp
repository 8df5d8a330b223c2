#include "stal3d/trainers/trainer.h"

#include <ATen/Parallel.h>

#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/trainers/stage/stages.h"
#include "stal3d/trainers/stage/training_run.h"

namespace stal3d::trainers {
namespace {

// What the run cost, from metrics.jsonl (which resume keeps consistent): optimizer steps and the
// seconds spent in steps, pseudo-label rounds and evaluations, with the thread count of this
// process (the seconds of a resumed run add up its pieces).
nlohmann::json compute(const TrainingRun& r) {
  double step_s = 0, round_s = 0, eval_s = 0;
  int64_t steps = 0, rounds_done = 0;
  for (const nlohmann::json& line : r.folder->metrics()) {
    const std::string kind = line.value("kind", "");
    if (kind == "step") ++steps, step_s += line.value("time/step_s", 0.0);
    if (kind == "round") ++rounds_done, round_s += line.value("time/round_s", 0.0);
    if (kind == "eval") eval_s += line.value("time/eval_s", 0.0);
  }
  return {{"steps", steps},     {"rounds", rounds_done}, {"step_s", step_s},
          {"round_s", round_s}, {"eval_s", eval_s},      {"total_s", step_s + round_s + eval_s},
          {"threads", at::get_num_threads()}, {"ranks", r.replicas.world()}};
}

nlohmann::json report(TrainingRun& r) {
  const nlohmann::json final_eval = r.evals.empty() ? nlohmann::json() : r.evals.back();
  nlohmann::json best = final_eval;
  for (const auto& e : r.evals) {
    if (e["ap"]["mean"]["3d"].get<double>() > best["ap"]["mean"]["3d"].get<double>()) best = e;
  }
  nlohmann::json out = {{"experiment", r.cfg.name},
                        {"tag", r.cfg.tag},
                        {"target", r.cfg.target.dataset.name + "/" + r.cfg.target.val_split},
                        {"metric", "AP_BEV / AP_3D, moderate, R40, IoU 0.7 car / 0.5 ped, cyc"},
                        {"final", final_eval},
                        {"best", best},
                        {"best_note", "the best evaluation is selected with target labels, as the ST3D code bases "
                                      "select their reported checkpoints; the final model is the unselected result"},
                        {"evaluations", r.evals},
                        {"compute", compute(r)}};
  r.folder->write_report(out);
  return out;
}

// Every enabled stage that has not finished, then the final evaluation. A resume continues the
// stage its checkpoint belongs to; a stage whose last epoch checkpoint exists but whose final file
// does not (a kill in between) gets its final file from that checkpoint.
nlohmann::json run_stages(TrainingRun& r) {
  r.prepare();
  std::optional<CheckpointState> latest;
  if (r.opt.resume && r.checkpoints->holds_a_run()) {
    ResumePoint point = r.checkpoints->find_resume_point();
    r.resume_path = point.path;
    latest = point.state;
    r.restore_metrics(*latest);
  }
  const config::ExperimentConfig& cfg = r.cfg;
  const bool in_pretrain = latest && latest->stage == "pretrain";
  const bool in_adapt = latest && latest->stage == "adapt";
  const bool pretrain_done = in_adapt || (in_pretrain && latest->epoch >= cfg.pretrain.epochs);
  const bool adapt_done = in_adapt && latest->epoch >= cfg.adapt.epochs;
  if (pretrain_done && in_pretrain) r.checkpoints->complete_final_file("pretrain", r.resume_path);
  if (adapt_done) r.checkpoints->complete_final_file("adapt", r.resume_path);
  if (cfg.pretrain.epochs > 0 && !pretrain_done) {
    pretrain(r, in_pretrain);
    if (!cfg.adapt.enabled || cfg.pretrain.eval_every > 0) r.evaluate("pretrain_final", "pretrain", cfg.pretrain.epochs);
  }
  if (cfg.adapt.enabled) {
    if (!adapt_done) {
      adapt(r, in_adapt);
    } else {
      load_model_weights(r.checkpoints->path("adapt_final.pt"), *r.model);
    }
    r.evaluate("final", "adapt", cfg.adapt.epochs);
  } else if (pretrain_done) {
    load_model_weights(r.checkpoints->path("pretrain_final.pt"), *r.model);
    r.evaluate("pretrain_final", "pretrain", cfg.pretrain.epochs);
  }
  return report(r);
}

}  // namespace

std::function<void(int64_t)> crash_after_steps(int64_t steps) {
  if (steps < 0) return {};
  return [steps](int64_t taken) {
    if (taken >= steps) throw SimulatedCrash("simulated crash after " + std::to_string(taken) + " steps");
  };
}

Trainer::Trainer(config::ExperimentConfig config, TrainerOptions options)
    : s_(std::make_unique<TrainingRun>(std::move(config), std::move(options))) {}

Trainer::~Trainer() = default;

nlohmann::json Trainer::run() {
  // The folder is held while a run runs, not while a finished (or failed) Trainer lives on.
  struct Release {
    TrainingRun& r;
    ~Release() {
      if (r.folder) r.folder->release_lock();
    }
  } release{*s_};
  return run_stages(*s_);
}

const std::string& Trainer::output_dir() const {
  static const std::string none;
  return s_->folder ? s_->folder->dir() : none;
}

}  // namespace stal3d::trainers
