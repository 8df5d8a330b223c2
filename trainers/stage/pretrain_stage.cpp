#include <c10/util/Exception.h>

#include "stal3d/data/augment/pipeline.h"
#include "stal3d/data/data_loader.h"
#include "stal3d/trainers/stage/epoch_loop.h"
#include "stal3d/trainers/stage/stages.h"

namespace stal3d::trainers {

void pretrain(TrainingRun& r, bool resume) {
  const config::PretrainConfig& p = r.cfg.pretrain;
  auto augment = std::make_shared<data::AugmentationPipeline>(r.cfg.source.dataset.augmentations, r.source_train.get());
  data::LoaderOptions lo;
  lo.batch_size = p.batch_size;
  lo.shuffle = true;
  lo.augment = !augment->empty();
  lo.drop_last = r.source_train->size() >= p.batch_size * r.replicas.world();
  lo.num_workers = r.cfg.num_workers;
  lo.seed = r.cfg.data_stream_seed();
  lo.voxels = config::voxel_grid(r.cfg.model, true);
  lo.shuffle_points = true;
  r.replicas.shard(lo);
  data::DataLoader loader(r.source_train, lo, augment);

  StageRun run = r.make_stage("pretrain", p.epochs, loader.num_batches() / p.accumulate_steps, p.optim);
  if (resume) {
    r.resume(run);
    r.say("resumed pretrain after epoch " + std::to_string(run.state.epoch));
  }
  r.model->train();
  r.losses = nn::LossComposer(r.cfg.model.loss_weights);
  EpochPlan plan;
  plan.micro_batches = p.accumulate_steps;
  plan.begin_epoch = [&](int64_t epoch) {
    augment->set_epoch(epoch);
    loader.set_epoch(epoch);
  };
  plan.micro_batch = [&](int64_t, at::Generator generator, double, StepTerms& terms) {
    std::optional<nn::Batch> batch = loader.next();
    TORCH_CHECK(batch.has_value(), "pretrain: the source loader ended early");
    batch->generator = generator;
    domain_pass(r, *batch, {true, false, 0.0, "", 1.0 / p.accumulate_steps}, terms);
  };
  plan.shown = [](const StepTerms& t, double lr) -> ProgressTerms {
    return {{"loss", t.at("total")}, {"cls", t.at("cls")}, {"loc", t.at("loc")}, {"lr", lr}};
  };
  plan.evaluate_after = [&](int64_t done) { return p.eval_every > 0 && done % p.eval_every == 0; };
  run_epochs(r, run, plan);
}

}  // namespace stal3d::trainers
