#include <c10/util/Exception.h>

#include <filesystem>

#include "stal3d/data/augment/pipeline.h"
#include "stal3d/data/data_loader.h"
#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/trainers/stage/epoch_loop.h"
#include "stal3d/trainers/stage/stages.h"

namespace stal3d::trainers {
namespace {

bool is_round_epoch(const config::PseudoLabelConfig& p, int64_t epoch) {
  for (int64_t e : p.update_epochs) {
    if (e == epoch) return true;
  }
  return epoch != 0 && epoch % p.interval == 0;
}

// Stage II's data: source batches with the source's augmentations, target batches (with their
// pseudo-labels) with the target's when adapt.target_augment; each cycles by its own rule.
struct AdaptData {
  std::shared_ptr<data::AugmentationPipeline> source_aug, target_aug;
  std::unique_ptr<data::DataLoader> source, target;
};

AdaptData open_adapt_data(TrainingRun& r) {
  const config::AdaptConfig& a = r.cfg.adapt;
  AdaptData d;
  d.source_aug = std::make_shared<data::AugmentationPipeline>(r.cfg.source.dataset.augmentations, r.source_train.get());
  d.target_aug = std::make_shared<data::AugmentationPipeline>(
      a.target_augment ? r.cfg.target.dataset.augmentations : data::AugmentationConfig{},
      r.cfg.target.dataset.class_names, nullptr);  // never a GT database from the target's labels
  data::LoaderOptions lo;
  lo.batch_size = a.batch_size;
  lo.shuffle = true;
  lo.num_workers = r.cfg.num_workers;
  lo.seed = r.cfg.data_stream_seed() + 1000003;  // the adaptation stage draws its own batches
  lo.voxels = config::voxel_grid(r.cfg.model, true);
  lo.shuffle_points = true;
  r.replicas.shard(lo);
  if (a.source.use && r.source_train) {
    data::LoaderOptions s = lo;
    s.augment = !d.source_aug->empty();
    s.drop_last = r.source_train->size() >= a.batch_size * r.replicas.world();
    d.source = std::make_unique<data::DataLoader>(r.source_train, s, d.source_aug);
  }
  if (a.target.use && r.target_train) {
    data::LoaderOptions t = lo;
    t.augment = !d.target_aug->empty();
    t.is_target = true;
    t.drop_last = r.target_train->size() >= a.batch_size * r.replicas.world();
    d.target = std::make_unique<data::DataLoader>(r.target_train, t, d.target_aug);
  }
  return d;
}

void start_methods(TrainingRun& r) {
  const config::AdaptConfig& a = r.cfg.adapt;
  r.losses = nn::LossComposer(r.cfg.model.loss_weights, a.source.weights, a.target.weights);
  for (const auto& m : r.methods) m->start_adaptation(r.model, r.losses);
}

// Stage II starts from the Stage-I weights (or adapt.init_checkpoint), or resumes its checkpoint.
void start_adapt(TrainingRun& r, StageRun& run, bool resume, bool pseudo) {
  const config::AdaptConfig& a = r.cfg.adapt;
  if (resume) {
    start_methods(r);
    r.resume(run);
    if (pseudo && run.state.round >= 0) {
      r.rounds->restore(run.state.round);
      r.target_train->set_pseudo_labels(r.rounds->dataset_labels());
    }
    r.say("resumed adapt after epoch " + std::to_string(run.state.epoch));
    return;
  }
  const std::string init = a.init_checkpoint.empty() ? r.checkpoints->path("pretrain_final.pt") : a.init_checkpoint;
  // Rank 0 reads the weights and broadcasts them: the other machines need no copy of the file.
  if (r.is_main()) {
    TORCH_CHECK(std::filesystem::exists(init), "adapt: the Stage-I weights ", init,
                " do not exist (set adapt.init_checkpoint or run pretrain first)");
    load_model_weights(init, *r.model);
  }
  r.sync_replicas();
  start_methods(r);
  r.say("adapt: starting from " + init);
}

}  // namespace

void adapt(TrainingRun& r, bool resume) {
  const config::AdaptConfig& a = r.cfg.adapt;
  AdaptData d = open_adapt_data(r);
  const bool pseudo = d.target && a.pseudo_label.enabled;
  // ST3D: an epoch is one pass over the target split; source batches cycle alongside.
  const int64_t micro = a.accumulate_steps;
  StageRun run = r.make_stage("adapt", a.epochs, (d.target ? d.target->num_batches() : d.source->num_batches()) / micro,
                              a.optim);
  start_adapt(r, run, resume, pseudo);
  if (pseudo && !r.rounds->has_thresholds()) calibrate_thresholds(r);
  // Without pseudo-labels target batches bring only the methods' terms; their labels never enter training.
  if (d.target && !pseudo) r.target_train->set_pseudo_labels(std::make_shared<std::map<std::string, data::PseudoLabels>>());

  int64_t source_cycle = 0;
  EpochPlan plan;
  plan.micro_batches = micro;
  plan.begin_epoch = [&](int64_t epoch) {
    if (pseudo && is_round_epoch(a.pseudo_label, epoch)) {
      pseudo_label_round(r, epoch);
      run.state.round = r.rounds->current_round();
      r.target_train->set_pseudo_labels(r.rounds->dataset_labels());
      r.model->train();
    }
    if (d.source) {
      d.source_aug->set_epoch(epoch);
      d.source->set_epoch(epoch * 1000);
      source_cycle = 0;
    }
    if (d.target) {
      d.target_aug->set_epoch(epoch);
      d.target->set_epoch(epoch);
    }
    r.model->train();
    for (const auto& m : r.methods) m->train();
  };
  plan.micro_batch = [&](int64_t epoch, at::Generator generator, double progress, StepTerms& terms) {
    if (d.source) {
      std::optional<nn::Batch> sb = d.source->next();
      if (!sb) {  // the source cycles: a fresh order, still a function of (seed, epoch)
        d.source->set_epoch(epoch * 1000 + ++source_cycle);
        sb = d.source->next();
      }
      TORCH_CHECK(sb.has_value(), "adapt: the source loader gives no batch");
      sb->generator = generator;
      domain_pass(r, *sb, {true, true, progress, "src/", 1.0 / micro}, terms);
    }
    if (d.target) {
      std::optional<nn::Batch> tb = d.target->next();
      TORCH_CHECK(tb.has_value(), "adapt: the target loader ended early");
      tb->generator = generator;
      domain_pass(r, *tb, {pseudo, true, progress, "tgt/", 1.0 / micro}, terms);
    }
  };
  plan.shown = [](const StepTerms& t, double lr) -> ProgressTerms { return {{"loss", t.at("total")}, {"lr", lr}}; };
  plan.evaluate_after = [&](int64_t done) {
    return a.eval_every > 0 ? done % a.eval_every == 0 : pseudo && is_round_epoch(a.pseudo_label, done);
  };
  run_epochs(r, run, plan);
}

}  // namespace stal3d::trainers
