#include "stal3d/trainers/stage/training_run.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <unistd.h>

#include <iomanip>
#include <iostream>
#include <sstream>

#include "stal3d/io/json_reader.h"
#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/modules/detectors/detector_factory.h"

namespace stal3d::trainers {

std::shared_ptr<data::Dataset> open_split(const config::DomainSetup& d, const std::string& split, int64_t max_frames) {
  std::shared_ptr<data::Dataset> ds = data::make_dataset(d.dataset, split);
  TORCH_CHECK(ds->size() > 0, d.dataset_path, ": split '", split, "' of ", d.dataset.root, " has no frames");
  if (max_frames > 0 && ds->size() > max_frames) ds->keep_first(max_frames);
  return ds;
}

TrainingRun::TrainingRun(config::ExperimentConfig c, TrainerOptions o)
    : cfg(std::move(c)), opt(std::move(o)), replicas(opt.process_group) {}

void TrainingRun::prepare() {
  const std::string out = opt.output_dir.empty() ? "output/" + cfg.name + "/" + cfg.tag : opt.output_dir;
  if (replicas.distributed()) {
    // Everything below must agree on every rank, whatever each was told.
    const std::vector<double> mine = {static_cast<double>(opt.resume), static_cast<double>(cfg.seed),
                                      static_cast<double>(cfg.data_stream_seed())};
    TORCH_CHECK(replicas.group().max(mine) == replicas.group().min(mine),
                "distributed: the ranks disagree on --resume, the seed or the data seed");
  }
  folder = std::make_unique<RunFolder>(out, is_main(), opt.resume, cfg.resolved);
  checkpoints = std::make_unique<CheckpointSet>(*folder, replicas);
  tty = opt.progress && isatty(1) != 0 && is_main();
  say("stal3d train: " + cfg.name + " (" + cfg.tag + ") -> " + out);
  if (replicas.distributed()) {
    const dist::DistOptions& d = replicas.group().options();
    say("data-parallel: " + std::to_string(replicas.world()) + " ranks (rendezvous " +
        (d.store_file.empty() ? "store " + d.master_addr + ":" + std::to_string(d.master_port)
                              : std::string("file store on this machine")) +
        "), global batch = ranks x batch_size x accumulate_steps");
  }

  at::manual_seed(static_cast<uint64_t>(cfg.seed));
  model = nn::make_detector(cfg.model.detector, cfg.model.model, cfg.model.pv_rcnn);
  model_json = io::load_json_file(cfg.model_path);
  methods = make_adaptation_methods(cfg.adapt);  // after the model: same initial weights for a seed
  if (opt.extra_methods)
    for (auto& m : opt.extra_methods(cfg)) methods.push_back(std::move(m));

  if (cfg.pretrain.epochs > 0 || (cfg.adapt.enabled && cfg.adapt.source.use))
    source_train = open_split(cfg.source, cfg.source.train_split, cfg.source.max_train_frames);
  target_val = open_split(cfg.target, cfg.target.val_split, cfg.target.max_val_frames);
  if (cfg.adapt.enabled && cfg.adapt.target.use) {
    target_train = open_split(cfg.target, cfg.target.train_split, cfg.target.max_train_frames);
    target_plain = open_split(cfg.target, cfg.target.train_split, cfg.target.max_train_frames);
    rounds = std::make_unique<PseudoLabelRounds>(cfg.adapt.pseudo_label, folder->path("ps_label"));
  }
  sync_replicas();
  say("source " + cfg.source.dataset.name + ": " + (source_train ? std::to_string(source_train->size()) : "-") +
      " train frames; target " + cfg.target.dataset.name + ": " +
      (target_train ? std::to_string(target_train->size()) : "-") + " train, " + std::to_string(target_val->size()) +
      " val frames");
}

StageRun TrainingRun::make_stage(const std::string& stage, int64_t epochs, int64_t iters_per_epoch,
                                 OneCycleOptions optim) {
  TORCH_CHECK(iters_per_epoch > 0, stage, ": no batch to train on");
  StageRun run;
  run.stage = stage;
  run.epochs = epochs;
  run.iters_per_epoch = iters_per_epoch;
  optim.total_steps = iters_per_epoch * epochs;
  run.grad_norm_clip = optim.grad_norm_clip;
  run.optimizer = std::make_unique<AdamOneCycle>(trainable(), optim);
  run.state.stage = stage;
  return run;
}

std::vector<at::Tensor> TrainingRun::trainable() const {
  std::vector<at::Tensor> p = model->parameters();
  for (const auto& m : methods) {
    for (const at::Tensor& t : m->parameters()) p.push_back(t);
  }
  return p;
}

void TrainingRun::sync_replicas() {
  if (!replicas.distributed()) return;
  std::vector<at::Tensor> t = model->parameters();
  for (const at::Tensor& b : model->buffers()) t.push_back(b);
  for (const auto& m : methods) {
    for (const at::Tensor& p : m->parameters()) t.push_back(p);
    for (const at::Tensor& b : m->buffers()) t.push_back(b);
  }
  replicas.broadcast(t);
}

void TrainingRun::sync_statistics() {
  if (!replicas.distributed()) return;
  replicas.average(model->buffers());
  for (const auto& m : methods) m->average_statistics(replicas);
}

void TrainingRun::set_domain(bool target) {
  for (const auto& m : methods) m->set_domain(target);
}

namespace {

// The parts of a checkpoint; `tensors` receives the methods' named tensors (left unset when none).
CheckpointParts checkpoint_parts(TrainingRun& r, StageRun& run, std::map<std::string, at::Tensor>& tensors) {
  CheckpointParts p;
  p.model = r.model.get();
  p.optimizer = run.optimizer ? &run.optimizer->adam() : nullptr;
  for (const auto& m : r.methods) {
    if (torch::nn::Module* module = m->module()) p.modules[m->name()] = module;
    for (auto& [k, v] : m->checkpoint_tensors()) tensors[k] = v;
  }
  if (!tensors.empty()) p.tensors = &tensors;
  return p;
}

}  // namespace

void TrainingRun::save(StageRun& run, const std::string& name) { write_checkpoint(run, name); }

void TrainingRun::save_epoch(StageRun& run) {
  if (replicas.distributed()) {
    const double divergence = replicas.divergence(trainable());
    const dist::AllReduceStats& a = replicas.last_allreduce();
    append_metrics({{"kind", "dist"}, {"stage", run.stage}, {"epoch", run.state.epoch}, {"step", run_step},
                    {"dist/replica_divergence", divergence}, {"dist/allreduce_bytes", a.bytes},
                    {"dist/allreduce_buckets", a.buckets}});
    if (divergence != 0) {
      std::ostringstream m;
      m << "warning: the replicas differ after epoch " << run.state.epoch << " (max fingerprint gap "
        << std::setprecision(4) << divergence << "); rank 0's weights are saved and broadcast";
      say(m.str());
    }
    sync_replicas();
  }
  write_checkpoint(run, std::nullopt);
}

void TrainingRun::write_checkpoint(StageRun& run, const std::optional<std::string>& name) {
  sync_statistics();
  std::map<std::string, at::Tensor> tensors;
  const CheckpointParts p = checkpoint_parts(*this, run, tensors);
  run.state.meta["experiment"] = cfg.resolved;
  run.state.meta["model_config"] = model_json;
  run.state.meta["target_shift_coor"] = cfg.target.dataset.shift_coor;
  run.state.meta["run_step"] = run_step;
  for (const auto& m : methods) m->before_save();
  if (name) {
    checkpoints->write(*name, p, run.state);
  } else {
    checkpoints->write_epoch(p, run.state);
  }
  for (const auto& m : methods) m->after_save();
}

void TrainingRun::resume(StageRun& run) {
  std::map<std::string, at::Tensor> tensors;
  const CheckpointParts p = checkpoint_parts(*this, run, tensors);
  run.state = load_checkpoint(resume_path, p);
  for (const auto& m : methods) m->restore_tensors(tensors);
  sync_replicas();
}

void TrainingRun::restore_metrics(const CheckpointState& state) {
  run_step = state.meta.value("run_step", int64_t{0});
  if (is_main()) evals = folder->truncate_metrics_after(run_step);
}

std::unique_ptr<ProgressBar> TrainingRun::bar(const StageRun& run, int64_t epoch) {
  ProgressBarOptions po;
  po.log_every = cfg.log_every;
  return std::make_unique<ProgressBar>(
      run.iters_per_epoch, run.stage + " " + std::to_string(epoch + 1) + "/" + std::to_string(run.epochs),
      is_main() ? std::cout : quiet, tty, po);
}

}  // namespace stal3d::trainers
