#include "stal3d/trainers/trainer.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <optional>
#include <sstream>
#include <unistd.h>

#include "stal3d/common/atomic_file.h"
#include "stal3d/common/progress_bar.h"
#include "stal3d/common/resident_memory.h"
#include "stal3d/config/adversarial_config.h"
#include "stal3d/config/json_reader.h"
#include "stal3d/data/augment/pipeline.h"
#include "stal3d/data/data_loader.h"
#include "stal3d/data/shard.h"
#include "stal3d/modules/adversarial/adversarial_alignment.h"
#include "stal3d/modules/norm/domain_batch_norm.h"
#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/trainers/checkpoint/run_lock.h"
#include "stal3d/trainers/evaluation/bev_snapshot.h"
#include "stal3d/trainers/evaluation/evaluate_model.h"
#include "stal3d/trainers/logging/epoch_summary.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/logging/tensorboard_mirror.h"
#include "stal3d/trainers/optim/one_cycle.h"
#include "stal3d/trainers/pseudo_label/pseudo_label_round.h"
#include "stal3d/trainers/pseudo_label/round_file.h"
#include "stal3d/viz/line_plot.h"

namespace stal3d::trainers {
namespace fs = std::filesystem;

namespace {

std::shared_ptr<data::Dataset> open_split(const config::DomainSetup& d, const std::string& split, int64_t max_frames) {
  std::shared_ptr<data::Dataset> ds = data::make_dataset(d.dataset, split);
  TORCH_CHECK(ds->size() > 0, d.dataset_path, ": split '", split, "' of ", d.dataset.root, " has no frames");
  if (max_frames > 0 && ds->size() > max_frames) ds->keep_first(max_frames);
  return ds;
}

// Step values that are measurements, not loss terms: logged under their own name, not summed.
bool is_diagnostic(const std::string& name) {
  return name.find("domain_acc") != std::string::npos || name.find("disparity") != std::string::npos;
}

std::string fmt(double v) {
  std::ostringstream s;
  s << std::setprecision(4) << v;
  return s.str();
}

// Stage I and II have their own one-cycle curve and optimizer; epochs are counted per stage.
struct StageRun {
  std::string stage;
  int64_t epochs = 0;
  int64_t iters_per_epoch = 0;
  std::unique_ptr<AdamOneCycle> optimizer;
  double grad_norm_clip = 0;  // <= 0: no clipping
  CheckpointState state;  // where the stage stands
};

StageRun make_stage(const std::string& stage, int64_t epochs, int64_t iters_per_epoch, OneCycleOptions optim,
                    std::vector<at::Tensor> parameters) {
  TORCH_CHECK(iters_per_epoch > 0, stage, ": no batch to train on");
  StageRun run;
  run.stage = stage;
  run.epochs = epochs;
  run.iters_per_epoch = iters_per_epoch;
  optim.total_steps = iters_per_epoch * epochs;
  run.grad_norm_clip = optim.grad_norm_clip;
  run.optimizer = std::make_unique<AdamOneCycle>(std::move(parameters), optim);
  run.state.stage = stage;
  return run;
}

}  // namespace

struct Trainer::State {
  State(config::ExperimentConfig c, TrainerOptions o) : cfg(std::move(c)), opt(std::move(o)) {}
  config::ExperimentConfig cfg;
  TrainerOptions opt;
  std::string out;
  std::ofstream log_file;
  std::unique_ptr<RunLock> run_lock;      // rank 0 only: one process per run folder
  std::unique_ptr<MetricsLog> metrics;  // rank 0 only
  std::unique_ptr<TensorBoardMirror> tensorboard;  // rank 0 only: metrics.jsonl as TensorBoard curves
  bool tty = false;
  std::shared_ptr<dist::ProcessGroup> pg;  // null: a single process
  std::ostream quiet{nullptr};             // where the other ranks' progress bars go
  dist::AllReduceStats allreduce;          // the last step's gradient all-reduce
  std::chrono::steady_clock::time_point step_start;  // for the metrics' time/step_s

  nn::SecondIoU model{nullptr};
  nn::AdversarialAlignment adversarial{nullptr};
  std::unique_ptr<nn::DomainBatchNorm> dsnorm;

  std::shared_ptr<data::Dataset> source_train, target_train, target_plain, target_val;
  std::unique_ptr<PseudoLabelRounds> rounds;

  int64_t steps_this_process = 0;
  int64_t empty_batches = 0;  // batches with no voxel in the model's range (a sign of a bad augmentation or range)
  const bool timing = std::getenv("STAL3D_TIMING") != nullptr;  // per-pass stage times on stderr
  int64_t run_step = 0;       // optimizer steps of the whole run (both stages), the metrics' "step"
  std::string resume_path;    // the checkpoint a resume starts from (find_resume_point)
  nlohmann::json model_json;  // the model config as read, stored in checkpoints for `stal3d infer`
  nlohmann::json evals = nlohmann::json::array();
  EpochSummary epoch_summary;

  bool is_main() const { return !pg || pg->is_main(); }
  int64_t world() const { return pg ? pg->world_size() : 1; }

  void say(const std::string& line) {
    if (!is_main()) return;
    std::cout << line << std::endl;
    if (log_file) log_file << line << std::endl;
  }

  std::string ckpt_path(const std::string& name) const { return out + "/ckpt/" + name; }

  // ---------------------------------------------------------------------------------------------
  void prepare() {
    out = opt.output_dir.empty() ? "output/" + cfg.name + "/" + cfg.tag : opt.output_dir;
    pg = opt.process_group;
    if (pg) {
      // Everything below must agree on every rank, whatever each was told.
      const std::vector<double> mine = {static_cast<double>(opt.resume), static_cast<double>(cfg.seed)};
      TORCH_CHECK(pg->max(mine) == pg->min(mine), "distributed: the ranks disagree on --resume or the seed");
    }
    if (is_main()) {
      run_lock = std::make_unique<RunLock>(out);
      for (const char* sub : {"ckpt", "ps_label", "eval", "plots"}) fs::create_directories(out + "/" + sub);
      TORCH_CHECK(opt.resume || !fs::exists(ckpt_path("latest.txt")), out,
                  " already holds a run (ckpt/latest.txt); pass --resume to continue it, or choose another --output "
                  "or tag (nothing was overwritten)");
      write_file_atomic(out + "/config.json", cfg.resolved.dump(2) + "\n");
      log_file.open(out + "/log.txt", std::ios::app);
      metrics = std::make_unique<MetricsLog>(out + "/metrics.jsonl");
      tensorboard = std::make_unique<TensorBoardMirror>(out + "/tensorboard", out, read_metrics(out + "/metrics.jsonl"));
    }
    tty = opt.progress && isatty(1) != 0 && is_main();
    say("stal3d train: " + cfg.name + " (" + cfg.tag + ") -> " + out);
    if (pg)
      say("data-parallel: " + std::to_string(world()) + " ranks (rendezvous " +
          (pg->options().store_file.empty()
               ? "store " + pg->options().master_addr + ":" + std::to_string(pg->options().master_port)
               : std::string("file store on this machine")) +
          "), global batch = ranks x batch_size x accumulate_steps");

    at::manual_seed(static_cast<uint64_t>(cfg.seed));
    model = nn::SecondIoU(cfg.model.model);
    model_json = config::load_json_file(cfg.model_path);
    if (cfg.adapt.enabled && !cfg.adapt.adversarial.is_null()) {
      adversarial = nn::AdversarialAlignment(config::parse_adversarial_config(
          cfg.adapt.adversarial, cfg.name + ": adapt.adversarial", model->backbone_2d->output_channels(),
          model->dense_head->num_anchors_per_location()));
    }
    // Validate the SFM block before any work is done; it applies when Stage II starts.
    if (cfg.adapt.enabled && !cfg.adapt.sfm.is_null()) (void)config::parse_sfm_config(cfg.adapt.sfm, cfg.name + ": adapt.sfm");

    if (cfg.pretrain.epochs > 0 || (cfg.adapt.enabled && cfg.adapt.source.use))
      source_train = open_split(cfg.source, cfg.source.train_split, cfg.source.max_train_frames);
    target_val = open_split(cfg.target, cfg.target.val_split, cfg.target.max_val_frames);
    if (cfg.adapt.enabled && cfg.adapt.target.use) {
      target_train = open_split(cfg.target, cfg.target.train_split, cfg.target.max_train_frames);
      target_plain = open_split(cfg.target, cfg.target.train_split, cfg.target.max_train_frames);
      rounds = std::make_unique<PseudoLabelRounds>(cfg.adapt.pseudo_label, out + "/ps_label");
    }
    sync_replicas();
    say("source " + cfg.source.dataset.name + ": " + (source_train ? std::to_string(source_train->size()) : "-") +
        " train frames; target " + cfg.target.dataset.name + ": " +
        (target_train ? std::to_string(target_train->size()) : "-") + " train, " + std::to_string(target_val->size()) +
        " val frames");
  }

  // ---------------------------------------------------------------------------------------------
  // Data parallelism. Every rank calls these at the same points, so the collectives pair up.
  std::vector<at::Tensor> state_tensors() const {
    std::vector<at::Tensor> t;
    for (const at::Tensor& p : model->parameters()) t.push_back(p);
    for (const at::Tensor& b : model->buffers()) t.push_back(b);
    if (adversarial) {
      for (const at::Tensor& p : adversarial->parameters()) t.push_back(p);
      for (const at::Tensor& b : adversarial->buffers()) t.push_back(b);
    }
    return t;
  }

  // Rank 0's weights everywhere (after construction and after loading weights).
  void sync_replicas() {
    if (pg) pg->broadcast(state_tensors());
  }

  // BatchNorm running statistics (and DSNorm's stored per-domain ones) averaged over the ranks, so
  // that labelling, evaluation and checkpoints use the statistics of all the data.
  void sync_statistics() {
    if (!pg) return;
    std::vector<at::Tensor> t = model->buffers();
    if (adversarial) {
      for (const at::Tensor& b : adversarial->buffers()) t.push_back(b);
    }
    if (dsnorm) {
      for (const auto& d : {nn::Domain::kSource, nn::Domain::kTarget}) {
        for (const auto& item : dsnorm->statistics(d)) t.push_back(item.value());
      }
    }
    pg->average(t);
  }

  // Mean gradients (and logged loss terms) over the ranks, before the optimizer step.
  void sync_gradients(std::map<std::string, double>& terms) {
    if (!pg) return;
    allreduce = pg->average_gradients(trainable());
    std::vector<double> v;
    for (const auto& [n, x] : terms) v.push_back(x);
    v = pg->sum(v);
    size_t i = 0;
    for (auto& [n, x] : terms) x = v[i++] / static_cast<double>(world());
  }

  // The replicas must be identical: compare a fingerprint of every parameter across the ranks.
  double replica_divergence() {
    if (!pg) return 0;
    std::vector<double> f;
    torch::NoGradGuard no_grad;
    for (const at::Tensor& p : trainable()) {
      const at::Tensor d = p.to(at::kDouble);
      f.push_back(d.sum().item<double>());
      f.push_back((d * d).sum().item<double>());
    }
    const std::vector<double> hi = pg->max(f), lo = pg->min(f);
    double worst = 0;
    for (size_t i = 0; i < f.size(); ++i) worst = std::max(worst, hi[i] - lo[i]);
    return worst;
  }

  // The global generator (the IoU head's RoI sampling) restarts for every micro-batch from
  // (seed, step, the micro-batch's place in the global batch): rank r's micro-batch m of a step is
  // global micro-batch m * ranks + r, so W ranks draw what one process accumulating W micro-batches
  // draws, and a resumed run draws what an uninterrupted one does.
  void seed_micro_batch(int64_t micro_index) const {
    const uint64_t global = static_cast<uint64_t>(micro_index * world() + (pg ? pg->rank() : 0));
    uint64_t h = static_cast<uint64_t>(cfg.seed) * 0x9E3779B97F4A7C15ull ^ static_cast<uint64_t>(run_step + 1);
    h = (h ^ (h >> 31)) * 0xBF58476D1CE4E5B9ull ^ global;
    h = (h ^ (h >> 29)) * 0x94D049BB133111EBull;
    at::manual_seed(h ^ (h >> 32));
  }

  void append_metrics(const nlohmann::json& line) {
    if (!metrics || line.is_null()) return;
    nlohmann::json stamped = line;
    if (!stamped.contains("wall_time")) stamped["wall_time"] = wall_time_now();
    metrics->append(stamped);
    tensorboard->add(stamped);
  }

  std::vector<at::Tensor> trainable() const {
    std::vector<at::Tensor> p = model->parameters();
    if (adversarial) {
      for (const at::Tensor& t : adversarial->parameters()) p.push_back(t);
    }
    return p;
  }

  // DSNorm's two sets of statistics travel in the checkpoint as named extras.
  std::map<std::string, at::Tensor> dsnorm_extras() const {
    std::map<std::string, at::Tensor> extras;
    if (!dsnorm) return extras;
    for (const auto& d : {nn::Domain::kSource, nn::Domain::kTarget}) {
      const std::string prefix = d == nn::Domain::kSource ? "dsnorm_source/" : "dsnorm_target/";
      for (const auto& item : dsnorm->statistics(d)) extras[prefix + item.key()] = item.value();
    }
    return extras;
  }

  void load_dsnorm_extras(const std::map<std::string, at::Tensor>& extras) {
    for (const auto& d : {nn::Domain::kSource, nn::Domain::kTarget}) {
      const std::string prefix = d == nn::Domain::kSource ? "dsnorm_source/" : "dsnorm_target/";
      torch::OrderedDict<std::string, at::Tensor> stats;
      for (const auto& [k, v] : extras) {
        if (k.rfind(prefix, 0) == 0) stats.insert(k.substr(prefix.size()), v);
      }
      dsnorm->load_statistics(d, stats);
    }
  }

  void set_domain(bool target) {
    if (dsnorm) dsnorm->set_domain(target ? nn::Domain::kTarget : nn::Domain::kSource);
  }

  CheckpointParts parts(StageRun& run) {
    CheckpointParts p;
    p.model = model.get();
    p.aux = adversarial ? adversarial.get() : nullptr;
    p.optimizer = run.optimizer ? &run.optimizer->adam() : nullptr;
    return p;
  }

  // Rank 0 writes; every rank returns once the file is complete (the next stage may read it).
  void save(StageRun& run, const std::string& name) {
    sync_statistics();
    if (!is_main()) {
      pg->barrier();
      return;
    }
    std::map<std::string, at::Tensor> extras = dsnorm_extras();
    CheckpointParts p = parts(run);
    if (dsnorm) p.tensors = &extras;
    run.state.meta["experiment"] = cfg.resolved;
    run.state.meta["model_config"] = model_json;
    run.state.meta["target_shift_coor"] = cfg.target.dataset.shift_coor;
    run.state.meta["run_step"] = run_step;
    // With DSNorm the model part carries the target statistics (what eval / infer / export read and
    // the run evaluates with), whichever domain's pass came last; the swap is bit-exact both ways.
    const nn::Domain live = dsnorm ? dsnorm->domain() : nn::Domain::kTarget;
    if (dsnorm) dsnorm->set_domain(nn::Domain::kTarget);
    save_checkpoint(ckpt_path(name), p, run.state);
    if (dsnorm) dsnorm->set_domain(live);
    if (pg) pg->barrier();
  }

  void save_epoch(StageRun& run) {
    if (pg) {
      const double divergence = replica_divergence();
      append_metrics({{"kind", "dist"}, {"stage", run.stage}, {"epoch", run.state.epoch}, {"step", run_step},
                      {"dist/replica_divergence", divergence}, {"dist/allreduce_bytes", allreduce.bytes},
                      {"dist/allreduce_buckets", allreduce.buckets}});
      if (divergence != 0)
        say("warning: the replicas differ after epoch " + std::to_string(run.state.epoch) + " (max fingerprint gap " +
            fmt(divergence) + "); rank 0's weights are saved and broadcast");
      sync_replicas();
    }
    const std::string name = run.stage + "_epoch_" + std::to_string(run.state.epoch) + ".pt";
    save(run, name);
    if (!is_main()) return;
    write_file_atomic(ckpt_path("latest.txt"), name + "\n");
    // Keep the two newest epoch files of the stage: a crash while writing can never leave none.
    const std::string stale = ckpt_path(run.stage + "_epoch_" + std::to_string(run.state.epoch - 2) + ".pt");
    if (run.state.epoch >= 2 && fs::exists(stale)) fs::remove(stale);
  }

  // ---------------------------------------------------------------------------------------------
  // One domain's forward + backward; returns the weighted loss terms (already backpropagated).
  // `scale` = 1 / micro-batches per step: the terms and gradients of a step are micro-batch means.
  // `align`: the adversarial branch joins (Stage II only: Stage I is the source-only pre-training,
  // and a classifier trained there on source batches alone would make Stage II start differently
  // after a resume, which reads no adversarial weights from the Stage-I file).
  void domain_pass(const nn::Batch& batch, const config::DomainLossConfig& w, bool detection, bool align,
                   double progress, int64_t step, const std::string& prefix, double scale,
                   std::map<std::string, double>& terms) {
    set_domain(batch.is_target.defined() && batch.is_target.any().item<bool>());
    if (batch.voxels.size(0) == 0) ++empty_batches;
    if (timing) {
      if (!model->stage_times) model->stage_times = std::make_shared<nn::StageTimes>();
      model->stage_times->clear();
    }
    const nn::DetectorOutput outp = model->forward(batch);
    at::Tensor loss = at::zeros({}, at::kFloat);
    if (detection) {
      const nn::DetectorLosses& l = outp.losses;
      const std::pair<const char*, at::Tensor> parts[] = {
          {"cls", l.cls * w.cls}, {"loc", l.loc * w.box}, {"dir", l.dir * w.box}, {"iou", l.iou * w.iou}};
      for (const auto& [name, value] : parts) {
        const at::Tensor weighted = value * w.weight;  // in float32, as it enters the sum
        terms[prefix + name] += weighted.item<double>() * scale;
        loss = loss + weighted;
      }
    }
    if (adversarial && align) {
      nn::AlignmentInputs in;
      in.spatial_features_2d = outp.spatial_features_2d;
      in.cls_map = outp.cls_map;
      in.cls_preds = outp.cls_preds;
      in.box_preds = outp.box_preds;
      in.anchors = model->dense_head->anchors;
      in.is_target = batch.is_target;
      in.progress = progress;
      const nn::AlignmentOutput adv = adversarial->forward(in);
      terms[prefix + "adv"] += adv.loss.item<double>() * scale;
      if (adv.domain_accuracy.defined()) terms[prefix + "domain_acc"] += adv.domain_accuracy.item<double>() * scale;
      if (adv.source_disparity.defined()) {
        const bool target = batch.is_target.defined() && batch.is_target.any().item<bool>();
        terms[prefix + "rg_disparity"] += (target ? adv.target_disparity : adv.source_disparity).item<double>() * scale;
      }
      loss = loss + adv.loss;
    }
    for (const auto& [name, value] : terms) {
      if (name.rfind(prefix, 0) == 0 && !std::isfinite(value)) {
        std::ostringstream m;
        m << "step " << step << ": non-finite loss term " << name << " = " << value << " (";
        for (const auto& [n, v] : terms) m << n << "=" << v << " ";
        m << "); stopping. The last good checkpoint is " << last_checkpoint_name();
        throw std::runtime_error(m.str());
      }
    }
    if (timing) model->stage_times->begin_backward();
    if (loss.requires_grad()) (scale == 1.0 ? loss : loss * scale).backward();
    if (timing) {
      nn::StageTimes& t = *model->stage_times;
      t.end_backward("backbone_3d_and_compression");
      std::cerr << prefix << "forward " << nn::StageTimes::format(t.forward) << "\n"
                << prefix << "backward (with the adversarial branch's) " << nn::StageTimes::format(t.backward)
                << "; " << batch.voxels.size(0) << " voxels\n";
    }
  }

  // The checkpoint ckpt/latest.txt names (full path), or "" before the first one.
  std::string latest_checkpoint() const {
    std::ifstream in(ckpt_path("latest.txt"));
    std::string name;
    std::getline(in, name);
    return name.empty() ? "" : ckpt_path(name);
  }

  // Where a resume starts: the checkpoint latest.txt names when it reads back intact, else the
  // newest epoch checkpoint that does (adapt before pretrain, later epochs first), with a warning;
  // an error when none does.
  std::optional<CheckpointState> find_resume_point() {
    const std::string named = latest_checkpoint();
    std::string why;
    try {
      CheckpointState s = read_checkpoint_state(named);
      resume_path = named;
      return s;
    } catch (const c10::Error& e) {
      why = e.what_without_backtrace();
    }
    std::vector<std::pair<std::pair<int, int64_t>, std::string>> candidates;
    for (const auto& e : fs::directory_iterator(out + "/ckpt")) {
      const std::string f = e.path().filename().string();
      for (const auto& [stage, rank] : {std::pair<std::string, int>{"adapt", 1}, {"pretrain", 0}}) {
        const std::string head = stage + "_epoch_";
        if (f.rfind(head, 0) != 0 || e.path().extension() != ".pt" || e.path().string() == named) continue;
        const std::string digits = f.substr(head.size(), f.size() - head.size() - 3);
        if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) continue;
        candidates.push_back({{rank, std::stoll(digits)}, e.path().string()});
      }
    }
    std::sort(candidates.rbegin(), candidates.rend());
    for (const auto& [key, path] : candidates) {
      try {
        CheckpointState s = read_checkpoint_state(path);
        say("warning: resume: " + why + "; resuming from the newest intact checkpoint, " + path);
        resume_path = path;
        return s;
      } catch (const c10::Error&) {
      }
    }
    TORCH_CHECK(false, "resume: ", why, ", and no other checkpoint in ", out, "/ckpt reads back intact");
  }

  // A run killed after a stage's last epoch checkpoint but before its final file: the final file is
  // that epoch checkpoint (nothing changes the weights in between).
  void complete_final_file(const std::string& stage) {
    const std::string final_path = ckpt_path(stage + "_final.pt");
    if (!is_main() || fs::exists(final_path)) return;
    std::ifstream in(resume_path, std::ios::binary);
    std::stringstream bytes;
    bytes << in.rdbuf();
    write_file_atomic(final_path, bytes.str());
    say("resume: " + final_path + " was missing; written from " + resume_path);
  }

  std::string last_checkpoint_name() const {
    const std::string path = latest_checkpoint();
    return path.empty() ? "(none yet)" : path;
  }

  void after_step(StageRun& run, int64_t epoch, double lr, double grad_norm, std::map<std::string, double>& terms) {
    double total = 0;
    for (const auto& [n, v] : terms) {
      if (!is_diagnostic(n)) total += v;
    }
    TORCH_CHECK(std::isfinite(grad_norm), "step ", run_step + 1, ": non-finite gradient norm ", grad_norm,
                "; stopping. The last good checkpoint is ", last_checkpoint_name());
    ++run.state.global_step;
    ++run_step;
    const double step_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - step_start).count();
    const bool clipped = run.grad_norm_clip > 0 && grad_norm > run.grad_norm_clip;
    nlohmann::json line = {{"kind", "step"}, {"stage", run.stage}, {"epoch", epoch},  {"step", run_step},
                           {"lr", lr},       {"grad_norm", grad_norm}, {"clipped", clipped},
                           {"loss/total", total}, {"time/step_s", step_s},
                           {"mem/rss_mb", resident_memory_mb()}};
    for (const auto& [n, v] : terms) (is_diagnostic(n) ? line[n] : line["loss/" + n]) = v;
    if (pg) {
      line["dist/allreduce_ms"] = allreduce.seconds * 1e3;
      line["dist/allreduce_bytes"] = allreduce.bytes;
    }
    append_metrics(line);
    terms["total"] = total;
    epoch_summary.add(terms, clipped);
    ++steps_this_process;
    if (opt.crash_after_steps >= 0 && steps_this_process >= opt.crash_after_steps)
      throw SimulatedCrash("simulated crash after " + std::to_string(steps_this_process) + " steps");
  }

  void warn_empty_batches(const std::string& stage, int64_t epoch) {
    if (empty_batches > 0)
      say("warning: " + stage + " epoch " + std::to_string(epoch + 1) + ": " + std::to_string(empty_batches) +
          " batches had no point inside the model's point_cloud_range (check the augmentations: a flip or "
          "rotation can move a front-only scene out of range)");
    empty_batches = 0;
  }

  std::unique_ptr<ProgressBar> bar(const StageRun& run, int64_t epoch) {
    ProgressBarOptions po;
    po.log_every = cfg.log_every;
    return std::make_unique<ProgressBar>(
        run.iters_per_epoch, run.stage + " " + std::to_string(epoch + 1) + "/" + std::to_string(run.epochs),
        is_main() ? std::cout : quiet, tty, po);
  }

  // ---------------------------------------------------------------------------------------------
  // Rank 0 evaluates while the others wait (within the group's timeout).
  void evaluate(const std::string& name, const std::string& stage, int64_t epoch) {
    sync_statistics();
    if (!is_main()) {
      pg->barrier();
      return;
    }
    evaluate_here(name, stage, epoch);
    if (pg) pg->barrier();
  }

  void evaluate_here(const std::string& name, const std::string& stage, int64_t epoch) {
    const auto start = std::chrono::steady_clock::now();
    EvaluateOptions eo;
    eo.classes = cfg.eval.classes;
    eo.fov_filter = cfg.eval.fov_filter;
    eo.voxels = data::voxel_grid(cfg.model, false);
    eo.out_dir = out + "/eval/" + name;
    eo.show_progress = tty;
    set_domain(true);
    const EvaluateResult r = evaluate_model(model, target_val, eo);
    nlohmann::json entry = {{"kind", "eval"}, {"name", name}, {"stage", stage}, {"epoch", epoch},
                            {"step", run_step}, {"round", current_round()}, {"ap", r.summary}};
    for (const auto& [cls, v] : r.summary.items()) {
      entry[std::string(kApPrefix) + cls + "_bev_moderate_r40"] = v["bev"];
      entry[std::string(kApPrefix) + cls + "_3d_moderate_r40"] = v["3d"];
    }
    entry["boxes"] = r.boxes;
    for (const auto& [cls, v] : r.boxes.items()) {
      for (const char* k : {"dl", "dw", "dh"})
        if (v.contains(k)) entry[std::string(kSizePrefix) + cls + "_" + k] = v[k];
    }
    entry["time/eval_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    // The first val frame, the same at every evaluation: its picture shows how the model changes.
    const std::string picture = "eval/" + name + "/bev.png";
    viz::BevView view;
    const std::vector<double>& range = eo.voxels.point_cloud_range;
    view.x_min = range[0], view.y_min = range[1], view.x_max = range[3], view.y_max = range[4];
    view.pixels_per_metre = 6;
    write_bev_snapshot(model, target_val, 0, eo.voxels, view, out + "/" + picture);
    entry[kImageKey] = picture;
    append_metrics(entry);
    evals.push_back(entry);
    std::ostringstream line;
    line << "eval " << name << " on " << cfg.target.dataset.name << "/" << cfg.target.val_split
         << " (AP_BEV / AP_3D, moderate, R40):";
    for (const auto& cls : cfg.eval.classes) line << " " << cls << " " << fmt(r.summary[cls]["bev"].get<double>()) << " / "
                                                  << fmt(r.summary[cls]["3d"].get<double>());
    say(line.str());
  }

  // ---------------------------------------------------------------------------------------------
  void shard(data::LoaderOptions& lo) const {
    if (!pg) return;
    lo.shard_rank = pg->rank();
    lo.shard_count = pg->world_size();
  }

  void pretrain(const std::optional<CheckpointState>& resume_from) {
    const config::PretrainConfig& p = cfg.pretrain;
    auto augment = std::make_shared<data::AugmentationPipeline>(cfg.source.dataset.augmentations,
                                                                cfg.source.dataset_path, source_train.get());
    data::LoaderOptions lo;
    lo.batch_size = p.batch_size;
    lo.shuffle = true;
    lo.augment = !augment->empty();
    lo.drop_last = source_train->size() >= p.batch_size * world();
    lo.num_workers = cfg.num_workers;
    lo.seed = cfg.seed;
    lo.voxels = data::voxel_grid(cfg.model, true);
    lo.shuffle_points = true;
    shard(lo);
    data::DataLoader loader(source_train, lo, augment);

    const int64_t micro = p.accumulate_steps;
    StageRun run = make_stage("pretrain", p.epochs, loader.num_batches() / micro, p.optim, trainable());
    if (resume_from) {
      run.state = load_checkpoint(resume_path, parts(run));
      sync_replicas();
      restore_metrics(run.state);
      say("resumed pretrain after epoch " + std::to_string(run.state.epoch));
    }
    model->train();
    for (int64_t epoch = run.state.epoch; epoch < run.epochs; ++epoch) {
      augment->set_epoch(epoch);
      loader.set_epoch(epoch);
      auto progress = bar(run, epoch);
      for (int64_t i = 0; i < run.iters_per_epoch;) {
        step_start = std::chrono::steady_clock::now();
        run.optimizer->zero_grad();
        std::map<std::string, double> terms;
        for (int64_t m = 0; m < micro; ++m) {
          seed_micro_batch(m);
          std::optional<nn::Batch> batch = loader.next();
          TORCH_CHECK(batch.has_value(), "pretrain: the source loader ended early");
          domain_pass(*batch, config::DomainLossConfig{}, true, false, 0.0, run_step + 1, "", 1.0 / micro, terms);
        }
        sync_gradients(terms);
        const double lr = run.optimizer->schedule().lr(run.state.global_step);
        const double gnorm = run.optimizer->step(run.state.global_step);
        after_step(run, epoch, lr, gnorm, terms);
        progress->update(++i, {{"loss", terms["total"]}, {"cls", terms["cls"]}, {"loc", terms["loc"]}, {"lr", lr}});
      }
      progress->finish();
      warn_empty_batches(run.stage, epoch);
      append_metrics(epoch_summary.take(run.stage, epoch + 1, run_step));
      run.state.epoch = epoch + 1;
      const bool last = epoch + 1 == run.epochs;
      if (!last && p.eval_every > 0 && (epoch + 1) % p.eval_every == 0)
        evaluate("pretrain_epoch_" + std::to_string(epoch + 1), "pretrain", epoch + 1);
      save_epoch(run);
    }
    save(run, "pretrain_final.pt");
    say("pretrain done: " + std::to_string(run.state.global_step) + " steps");
  }

  // Lines written after the checkpoint belong to steps that will run again.
  void restore_metrics(const CheckpointState& state) {
    run_step = state.meta.value("run_step", int64_t{0});
    if (!is_main()) return;
    metrics->truncate_after(run_step);
    const std::vector<nlohmann::json> kept = read_metrics(out + "/metrics.jsonl");
    tensorboard->rebuild(kept);
    evals = nlohmann::json::array();
    for (const nlohmann::json& line : kept) {
      if (line.value("kind", "") == "eval") evals.push_back(line);
    }
  }

  // ---------------------------------------------------------------------------------------------
  static bool is_round_epoch(const config::PseudoLabelConfig& p, int64_t epoch) {
    for (int64_t e : p.update_epochs) {
      if (e == epoch) return true;
    }
    return epoch != 0 && epoch % p.interval == 0;
  }

  void apply_sfm() {
    if (!cfg.adapt.sfm.is_null())
      config::apply_sfm(config::parse_sfm_config(cfg.adapt.sfm, cfg.name + ": adapt.sfm"), model->options);
  }

  // One round of pseudo-labels. Data-parallel ranks each label blocks of the target split (the
  // blocks a single process would batch), swap their shares through the store, and all merge the
  // same labels into identical memory banks; rank 0 writes the round file.
  nlohmann::json pseudo_label_round(int64_t epoch) {
    const data::VoxelGridOptions voxels = data::voxel_grid(cfg.model, false);
    if (!pg) return rounds->generate(model, target_plain, voxels, epoch, tty);
    sync_statistics();
    const std::vector<int64_t> mine =
        data::shard_blocks(target_plain->size(), PseudoLabelRounds::kPredictBatch, pg->rank(), pg->world_size());
    const PseudoLabelMap labels = rounds->predict(model, target_plain, mine, voxels, epoch, tty);
    const int64_t round = rounds->current_round() + 1;
    const std::vector<std::string> shares =
        pg->all_gather("pseudo_labels_round_" + std::to_string(round), round_to_text(round, labels));
    PseudoLabelMap all;
    for (size_t r = 0; r < shares.size(); ++r) {
      for (auto& [id, boxes] : round_from_text(shares[r], "rank " + std::to_string(r) + "'s pseudo-labels").labels)
        all.emplace(id, std::move(boxes));
    }
    TORCH_CHECK(static_cast<int64_t>(all.size()) == target_plain->size(), "distributed: the ranks labelled ",
                all.size(), " distinct frames of ", target_plain->size());
    nlohmann::json stats = rounds->merge(std::move(all), target_plain, is_main());
    pg->barrier();  // the round file exists before anyone goes on
    return stats;
  }

  int64_t current_round() const { return rounds ? rounds->current_round() : -1; }

  // The source_precision rule, before the first round: the Stage-I weights label the labelled
  // source val split once and the calibrated thresholds serve every round. Every rank calibrates on
  // the whole split: the same weights give the same boxes, so no exchange is needed.
  void calibrate_thresholds() {
    const auto start = std::chrono::steady_clock::now();
    const std::shared_ptr<data::Dataset> source_val =
        open_split(cfg.source, cfg.source.val_split, cfg.source.max_val_frames);
    set_domain(false);
    const nlohmann::json c = rounds->calibrate(model, source_val, data::voxel_grid(cfg.model, false), tty);
    model->train();
    nlohmann::json line = {{"kind", "calibration"}, {"step", run_step + 1}, {"thresholds", c["thresholds"]},
                           {"frames", c["frames"]}, {"details", c}};
    line["time/calibration_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    append_metrics(line);
    say("pseudo-label thresholds calibrated on " + cfg.source.dataset.name + "/" + cfg.source.val_split + " (" +
        std::to_string(source_val->size()) + " frames, precision " + c["pos_precision"].dump() + " / " +
        c["neg_precision"].dump() + "): pos " + c["thresholds"]["pos"].dump() + ", neg " +
        c["thresholds"]["neg"].dump());
  }

  void adapt(const std::optional<CheckpointState>& resume_from) {
    const config::AdaptConfig& a = cfg.adapt;
    apply_sfm();
    const bool use_source = a.source.use && source_train != nullptr;
    const bool use_target = a.target.use && target_train != nullptr;
    const bool pseudo = use_target && a.pseudo_label.enabled;

    auto source_aug = std::make_shared<data::AugmentationPipeline>(cfg.source.dataset.augmentations,
                                                                   cfg.source.dataset_path, source_train.get());
    auto target_aug = std::make_shared<data::AugmentationPipeline>(
        a.target_augment ? cfg.target.dataset.augmentations : nlohmann::json::array(), cfg.target.dataset_path,
        cfg.target.dataset.class_names, nullptr);  // never a GT database from the target's labels
    data::LoaderOptions lo;
    lo.batch_size = a.batch_size;
    lo.shuffle = true;
    lo.num_workers = cfg.num_workers;
    lo.seed = cfg.seed + 1000003;  // the adaptation stage draws its own batches
    lo.voxels = data::voxel_grid(cfg.model, true);
    lo.shuffle_points = true;
    shard(lo);
    std::unique_ptr<data::DataLoader> source_loader, target_loader;
    if (use_source) {
      data::LoaderOptions s = lo;
      s.augment = !source_aug->empty();
      s.drop_last = source_train->size() >= a.batch_size * world();
      source_loader = std::make_unique<data::DataLoader>(source_train, s, source_aug);
    }
    if (use_target) {
      data::LoaderOptions t = lo;
      t.augment = !target_aug->empty();
      t.is_target = true;
      t.drop_last = target_train->size() >= a.batch_size * world();
      target_loader = std::make_unique<data::DataLoader>(target_train, t, target_aug);
    }

    // ST3D: an epoch is one pass over the target split; source batches cycle alongside.
    const int64_t micro = a.accumulate_steps;
    StageRun run = make_stage("adapt", a.epochs,
                              (target_loader ? target_loader->num_batches() : source_loader->num_batches()) / micro,
                              a.optim, trainable());

    if (resume_from) {
      if (a.dsnorm) dsnorm = std::make_unique<nn::DomainBatchNorm>(*model);
      std::map<std::string, at::Tensor> extras = dsnorm_extras();
      CheckpointParts p = parts(run);
      if (dsnorm) p.tensors = &extras;
      run.state = load_checkpoint(resume_path, p);
      if (dsnorm) load_dsnorm_extras(extras);
      sync_replicas();
      restore_metrics(run.state);
      if (pseudo && run.state.round >= 0) {
        rounds->restore(run.state.round);
        target_train->set_pseudo_labels(rounds->dataset_labels());
      }
      say("resumed adapt after epoch " + std::to_string(run.state.epoch));
    } else {
      const std::string init = a.init_checkpoint.empty() ? ckpt_path("pretrain_final.pt") : a.init_checkpoint;
      // Rank 0 reads the weights and broadcasts them: the other machines need no copy of the file.
      if (is_main()) {
        TORCH_CHECK(fs::exists(init), "adapt: the Stage-I weights ", init,
                    " do not exist (set adapt.init_checkpoint or run pretrain first)");
        load_model_weights(init, *model);
      }
      sync_replicas();
      // DSNorm: both domains start from the pre-trained statistics.
      if (a.dsnorm) dsnorm = std::make_unique<nn::DomainBatchNorm>(*model);
      say("adapt: starting from " + init);
    }
    if (pseudo && !rounds->has_thresholds()) calibrate_thresholds();
    if (use_target && !pseudo) {
      // Target batches bring only the adversarial term; their labels never enter training.
      target_train->set_pseudo_labels(std::make_shared<std::map<std::string, data::PseudoLabels>>());
    }

    int64_t source_cycle = 0;
    for (int64_t epoch = run.state.epoch; epoch < run.epochs; ++epoch) {
      if (pseudo && is_round_epoch(a.pseudo_label, epoch)) {
        set_domain(true);
        const auto round_start = std::chrono::steady_clock::now();
        const nlohmann::json stats = pseudo_label_round(epoch);
        run.state.round = rounds->current_round();
        nlohmann::json line = {{"kind", "round"}, {"round", run.state.round}, {"epoch", epoch},
                               {"step", run_step + 1}};  // it precedes step run_step + 1: replayed on resume
        for (const char* k : {"positive", "ignored", "fresh_positive", "fresh_ignored", "matched", "added", "removed",
                              "candidates", "kept_positive"})
          line[std::string(kPseudoPrefix) + k] = stats[k];
        if (stats.contains("quality")) {
          const std::string q = kQualityPrefix;
          line[q + "bank_precision"] = stats["quality"]["total"]["precision"];
          line[q + "bank_recall"] = stats["quality"]["total"]["recall"];
          line[q + "fresh_precision"] = stats["fresh_quality"]["total"]["precision"];
          line[q + "fresh_recall"] = stats["fresh_quality"]["total"]["recall"];
        }
        line["thresholds"] = stats["thresholds"];
        line["time/round_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - round_start).count();
        line["details"] = stats;
        append_metrics(line);
        say("pseudo-labels round " + std::to_string(run.state.round) + " (epoch " + std::to_string(epoch) +
            "): " + stats["summary"].get<std::string>());
        target_train->set_pseudo_labels(rounds->dataset_labels());
        model->train();
      }
      if (source_loader) {
        source_aug->set_epoch(epoch);
        source_loader->set_epoch(epoch * 1000);
        source_cycle = 0;
      }
      if (target_loader) {
        target_aug->set_epoch(epoch);
        target_loader->set_epoch(epoch);
      }
      model->train();
      if (adversarial) adversarial->train();
      auto progress = bar(run, epoch);
      for (int64_t i = 0; i < run.iters_per_epoch; ++i) {
        const double frac = static_cast<double>(run.state.global_step) / std::max<int64_t>(1, run.iters_per_epoch * run.epochs);
        step_start = std::chrono::steady_clock::now();
        run.optimizer->zero_grad();
        std::map<std::string, double> terms;
        for (int64_t m = 0; m < micro; ++m) {
          seed_micro_batch(m);
          if (source_loader) {
            std::optional<nn::Batch> sb = source_loader->next();
            if (!sb) {  // the source cycles: a fresh order, still a function of (seed, epoch)
              source_loader->set_epoch(epoch * 1000 + ++source_cycle);
              sb = source_loader->next();
            }
            TORCH_CHECK(sb.has_value(), "adapt: the source loader gives no batch");
            domain_pass(*sb, a.source, true, true, frac, run_step + 1, "src/", 1.0 / micro, terms);
          }
          if (target_loader) {
            std::optional<nn::Batch> tb = target_loader->next();
            TORCH_CHECK(tb.has_value(), "adapt: the target loader ended early");
            domain_pass(*tb, a.target, pseudo, true, frac, run_step + 1, "tgt/", 1.0 / micro, terms);
          }
        }
        sync_gradients(terms);
        const double lr = run.optimizer->schedule().lr(run.state.global_step);
        const double gnorm = run.optimizer->step(run.state.global_step);
        after_step(run, epoch, lr, gnorm, terms);
        progress->update(i + 1, {{"loss", terms["total"]}, {"lr", lr}});
      }
      progress->finish();
      warn_empty_batches(run.stage, epoch);
      append_metrics(epoch_summary.take(run.stage, epoch + 1, run_step));
      run.state.epoch = epoch + 1;
      const bool last = epoch + 1 == run.epochs;
      const bool eval_now = a.eval_every > 0 ? (epoch + 1) % a.eval_every == 0
                                             : pseudo && is_round_epoch(a.pseudo_label, epoch + 1);
      if (!last && eval_now) evaluate("adapt_epoch_" + std::to_string(epoch + 1), "adapt", epoch + 1);
      save_epoch(run);
    }
    save(run, "adapt_final.pt");
    say("adapt done: " + std::to_string(run.state.global_step) + " steps");
  }

  // ---------------------------------------------------------------------------------------------
  nlohmann::json run() {
    prepare();
    std::optional<CheckpointState> latest;
    if (opt.resume && fs::exists(ckpt_path("latest.txt"))) latest = find_resume_point();
    if (latest) restore_metrics(*latest);
    const bool pretrain_done =
        latest && (latest->stage == "adapt" || (latest->stage == "pretrain" && latest->epoch >= cfg.pretrain.epochs));
    if (pretrain_done && latest->stage == "pretrain") complete_final_file("pretrain");
    if (latest && latest->stage == "adapt" && latest->epoch >= cfg.adapt.epochs) complete_final_file("adapt");
    if (cfg.pretrain.epochs > 0 && !pretrain_done) {
      pretrain(latest && latest->stage == "pretrain" ? latest : std::nullopt);
      if (!cfg.adapt.enabled || cfg.pretrain.eval_every > 0) evaluate("pretrain_final", "pretrain", cfg.pretrain.epochs);
    }
    const bool adapting = cfg.adapt.enabled;
    if (adapting) {
      const bool adapt_done = latest && latest->stage == "adapt" && latest->epoch >= cfg.adapt.epochs;
      if (!adapt_done) adapt(latest && latest->stage == "adapt" ? latest : std::nullopt);
      else load_model_weights(ckpt_path("adapt_final.pt"), *model);
      evaluate("final", "adapt", cfg.adapt.epochs);
    } else if (pretrain_done) {
      load_model_weights(ckpt_path("pretrain_final.pt"), *model);
      evaluate("pretrain_final", "pretrain", cfg.pretrain.epochs);
    }
    return report();
  }

  // What the run cost, from metrics.jsonl (which resume keeps consistent): optimizer steps and the
  // seconds spent in steps, pseudo-label rounds and evaluations, with the thread count of this
  // process (the seconds of a resumed run add up its pieces).
  nlohmann::json compute() const {
    double step_s = 0, round_s = 0, eval_s = 0;
    int64_t steps = 0, rounds_done = 0;
    if (is_main()) {
      for (const nlohmann::json& line : read_metrics(out + "/metrics.jsonl")) {
        const std::string kind = line.value("kind", "");
        if (kind == "step") ++steps, step_s += line.value("time/step_s", 0.0);
        if (kind == "round") ++rounds_done, round_s += line.value("time/round_s", 0.0);
        if (kind == "eval") eval_s += line.value("time/eval_s", 0.0);
      }
    }
    return {{"steps", steps},
            {"rounds", rounds_done},
            {"step_s", step_s},
            {"round_s", round_s},
            {"eval_s", eval_s},
            {"total_s", step_s + round_s + eval_s},
            {"threads", at::get_num_threads()},
            {"ranks", world()}};
  }

  nlohmann::json report() {
    nlohmann::json final_eval = evals.empty() ? nlohmann::json() : evals.back();
    nlohmann::json best = final_eval;
    for (const auto& e : evals) {
      if (e["ap"]["mean"]["3d"].get<double>() > best["ap"]["mean"]["3d"].get<double>()) best = e;
    }
    nlohmann::json r = {{"experiment", cfg.name},
                        {"tag", cfg.tag},
                        {"target", cfg.target.dataset.name + "/" + cfg.target.val_split},
                        {"metric", "AP_BEV / AP_3D, moderate, R40, IoU 0.7 car / 0.5 ped, cyc"},
                        {"final", final_eval},
                        {"best", best},
                        {"best_note", "the best evaluation is selected with target labels, as the ST3D code bases "
                                      "select their reported checkpoints; the final model is the unselected result"},
                        {"evaluations", evals},
                        {"compute", compute()}};
    if (!is_main()) return r;
    write_file_atomic(out + "/report.json", r.dump(2) + "\n");
    try {
      viz::plot_metrics(out + "/metrics.jsonl", out + "/plots");
    } catch (const std::exception& e) {
      say(std::string("plots skipped: ") + e.what());
    }
    return r;
  }
};

Trainer::Trainer(config::ExperimentConfig config, TrainerOptions options)
    : s_(std::make_unique<State>(std::move(config), std::move(options))) {}

Trainer::~Trainer() = default;

nlohmann::json Trainer::run() {
  // The folder is held while a run runs, not while a finished (or failed) Trainer lives on.
  struct Release {
    State& s;
    ~Release() { s.run_lock.reset(); }
  } release{*s_};
  return s_->run();
}

const std::string& Trainer::output_dir() const { return s_->out; }

}  // namespace stal3d::trainers
