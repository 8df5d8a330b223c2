// The Trainer end to end on tiny simulated data: Stage I, pseudo-label rounds, joint adaptation,
// evaluation and the run folder; a killed run resumed from its checkpoint ends with the weights of
// an uninterrupted one; empty pseudo-labels still train.

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "stal3d/config/config_loader.h"
#include "stal3d/config/experiment_config.h"
#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/modules/norm/domain_batch_norm.h"
#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/trainers/checkpoint/run_lock.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/pseudo_label/round_file.h"
#include "stal3d/trainers/trainer.h"
#include "support.h"
#include "test_files.h"
#include "trainers/tensorboard_reader.h"
#include "trainers/trainer_test_data.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("stal3d_trainer_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

config::ExperimentConfig experiment(const std::string& name, std::vector<std::string> extra) {
  std::vector<std::string> o = tiny_overrides();
  o.insert(o.end(), extra.begin(), extra.end());
  return config::load_experiment_config(source_path("configs/experiments/" + name + ".json"), o);
}

// STAL3D with a 1-epoch Stage I, 2 adaptation epochs, a round at every epoch, low thresholds so the
// barely trained model produces pseudo-labels at all.
std::vector<std::string> short_stal3d() {
  return {"pretrain.epochs=1", "pretrain.batch_size=2", "adapt.epochs=2", "adapt.batch_size=2",
          "adapt.pseudo_label.interval=1", "adapt.pseudo_label.threshold_rule=fixed",
          "adapt.pseudo_label.pos_thresh=[0.1]", "adapt.pseudo_label.neg_thresh=[0.05]"};
}

trainers::TrainerOptions options(const std::string& out, bool resume = false, int64_t crash_after = -1) {
  trainers::TrainerOptions t;
  t.output_dir = out;
  t.resume = resume;
  t.progress = false;
  t.on_step = trainers::crash_after_steps(crash_after);
  return t;
}

std::vector<at::Tensor> final_weights(const config::ExperimentConfig& cfg, const std::string& ckpt) {
  nn::SecondIoU model(cfg.model.model);
  trainers::load_model_weights(ckpt, *model);
  std::vector<at::Tensor> w;
  for (const auto& p : model->named_parameters()) w.push_back(p.value().clone());
  for (const auto& b : model->named_buffers()) w.push_back(b.value().clone());
  return w;
}

TEST(TrainerRun, PretrainRoundsAdaptEvaluateWriteTheRunFolder) {
  const std::string out = fresh_dir("full");
  std::vector<std::string> extra = short_stal3d();
  config::ExperimentConfig cfg = experiment("stal3d", extra);
  trainers::Trainer trainer(cfg, options(out));
  const nlohmann::json report = trainer.run();

  for (const char* f : {"config.json", "log.txt", "metrics.jsonl", "report.json", "ckpt/pretrain_final.pt",
                        "ckpt/adapt_final.pt", "ckpt/latest.txt", "ps_label/round_0.json", "ps_label/round_1.json",
                        "eval/final/result.json", "eval/final/result.txt", "eval/final/bev.png", "plots/loss.png"})
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  // One KITTI result file per target val frame.
  int64_t results = 0;
  for (const auto& e : fs::directory_iterator(out + "/eval/final/data")) results += e.path().extension() == ".txt";
  EXPECT_EQ(results, 4);

  int64_t steps = 0, rounds = 0, evals = 0, epochs = 0;
  std::vector<std::pair<int64_t, double>> total_loss;
  for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl")) {
    const std::string kind = r["kind"];
    EXPECT_TRUE(r["wall_time"].is_number()) << r.dump();
    if (kind == "step")
      total_loss.emplace_back(r["step"].get<int64_t>(), static_cast<float>(r["loss/total"].get<double>()));
    if (kind == "epoch") {
      // The epoch diagnostics: clipping share and the means of the step terms.
      ++epochs;
      EXPECT_GE(r["diag/clip_fraction"].get<double>(), 0.0);
      EXPECT_LE(r["diag/clip_fraction"].get<double>(), 1.0);
      if (r["stage"] == "adapt") {
        EXPECT_TRUE(r.contains("diag/src/domain_acc") && r.contains("diag/tgt/domain_acc") && r.contains("diag/tgt/adv"))
            << r.dump();
      }
    }
    if (kind == "round") {
      EXPECT_TRUE(r.contains("thresholds") && r.contains("pl_quality/bank_precision") &&
                  r.contains("pl_quality/fresh_recall") && r.contains("pseudo/candidates") && r.contains("time/round_s"))
          << r.dump();
      EXPECT_EQ(r["thresholds"]["pos"], nlohmann::json({0.1})) << "the fixed rule's thresholds";
    }
    if (kind == "eval") {
      EXPECT_TRUE(r.contains("boxes") && r["boxes"].contains("Car") && r.contains("time/eval_s")) << r.dump();
    }
    if (kind == "step") {
      ++steps;
      EXPECT_TRUE(r["clipped"].is_boolean());
      EXPECT_EQ(r["clipped"].get<bool>(), r["grad_norm"].get<double>() > 10.0);
      EXPECT_EQ(r["step"].get<int64_t>(), steps);  // one line per optimizer step, numbered across both stages
      if (r["stage"] == "adapt") {
        // STAL3D's terms: source detection + adversarial, target regression + adversarial, no target class term.
        EXPECT_TRUE(r.contains("loss/src/cls") && r.contains("loss/src/adv") && r.contains("loss/tgt/adv"));
        EXPECT_TRUE(r.contains("loss/tgt/loc"));
        EXPECT_EQ(r["loss/tgt/cls"].get<double>(), 0.0);
      }
    }
    rounds += kind == "round";
    evals += kind == "eval";
  }
  EXPECT_EQ(steps, 2 + 2 * 2);  // Stage I: 4 frames / batch 2; Stage II: 2 epochs of 2 target batches
  EXPECT_EQ(epochs, 1 + 2);
  EXPECT_EQ(rounds, 2);
  EXPECT_EQ(report["compute"]["steps"], steps);
  EXPECT_EQ(report["compute"]["rounds"], 2);
  EXPECT_GT(report["compute"]["total_s"].get<double>(), 0.0);
  // (size_error.png needs a matched detection, which the barely trained model may not have.)
  for (const char* png : {"plots/diagnostics.png", "plots/pseudo_label_quality.png"})
    EXPECT_TRUE(fs::exists(out + "/" + png)) << png;
  EXPECT_GE(evals, 1);
  EXPECT_EQ(report["final"]["name"], "final");
  EXPECT_TRUE(report["best"].contains("ap"));

  // TensorBoard mirrors metrics.jsonl: the same total loss at every step, a picture per evaluation.
  if (have_python3()) {
    const std::vector<std::string> files = event_files(out + "/tensorboard");
    ASSERT_EQ(files.size(), 1u);
    const std::optional<nlohmann::json> events = read_tfevents(files[0]);
    ASSERT_TRUE(events) << files[0];
    EXPECT_EQ(scalar_series(*events, "loss/total"), total_loss);
    EXPECT_EQ(static_cast<int64_t>((*events)["images"].size()), evals);
    EXPECT_FALSE(scalar_series(*events, "pseudo/positive").empty());
  }

  // The round file counts what the memory bank holds.
  const trainers::RoundFile round = trainers::read_round_file(out + "/ps_label/round_1.json");
  EXPECT_EQ(round.round, 1);
  EXPECT_EQ(static_cast<int64_t>(round.labels.size()), 4);

  // A second run into the same folder without --resume refuses and leaves it untouched.
  STAL3D_EXPECT_THROWS_WITH(trainers::Trainer(cfg, options(out)).run(), "--resume");
  EXPECT_TRUE(fs::exists(out + "/ckpt/adapt_final.pt"));
}

TEST(TrainerRun, KilledRunResumesToTheWeightsOfAnUninterruptedOne) {
  const std::vector<std::string> extra = short_stal3d();
  const config::ExperimentConfig cfg = experiment("stal3d", extra);
  const std::string straight = fresh_dir("straight");
  trainers::Trainer(cfg, options(straight)).run();

  const std::string killed = fresh_dir("killed");
  // Killed in the second adaptation epoch (2 Stage-I steps + 2 of epoch 1 + 1).
  EXPECT_THROW(trainers::Trainer(cfg, options(killed, false, 5)).run(), trainers::SimulatedCrash);
  EXPECT_FALSE(fs::exists(killed + "/ckpt/adapt_final.pt"));
  trainers::Trainer(cfg, options(killed, true)).run();

  const auto a = final_weights(cfg, straight + "/ckpt/adapt_final.pt");
  const auto b = final_weights(cfg, killed + "/ckpt/adapt_final.pt");
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(at::equal(a[i], b[i])) << "tensor " << i;
  // The replayed steps are not logged twice.
  int64_t steps = 0;
  for (const nlohmann::json& r : trainers::read_metrics(killed + "/metrics.jsonl")) steps += r["kind"] == "step";
  EXPECT_EQ(steps, 6);
  if (have_python3()) {
    // Nor do they show twice in TensorBoard: the resume rebuilt its event file.
    const std::vector<std::string> files = event_files(killed + "/tensorboard");
    ASSERT_EQ(files.size(), 1u);
    const std::optional<nlohmann::json> events = read_tfevents(files[0]);
    ASSERT_TRUE(events);
    std::vector<int64_t> logged;
    for (const auto& [step, v] : scalar_series(*events, "loss/total")) logged.push_back(step);
    EXPECT_EQ(logged, (std::vector<int64_t>{1, 2, 3, 4, 5, 6}));
  }
  // The rounds match too (the memory bank was restored, not rebuilt from scratch).
  std::ifstream r1(straight + "/ps_label/round_1.json"), r2(killed + "/ps_label/round_1.json");
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(r1), {}), std::string(std::istreambuf_iterator<char>(r2), {}));
}

// A torn or damaged newest checkpoint does not end the run: the resume starts from the
// newest one that reads back, and says so.
TEST(TrainerRun, ResumeFallsBackToTheNewestIntactCheckpoint) {
  const config::ExperimentConfig cfg = experiment("stal3d", short_stal3d());
  const std::string out = fresh_dir("fallback");
  EXPECT_THROW(trainers::Trainer(cfg, options(out, false, 5)).run(), trainers::SimulatedCrash);
  ASSERT_EQ(read_file_bytes(out + "/ckpt/latest.txt"), "adapt_epoch_1.pt\n");
  std::string bytes = read_file_bytes(out + "/ckpt/adapt_epoch_1.pt");
  bytes[bytes.size() / 2] ^= 0x10;
  std::ofstream(out + "/ckpt/adapt_epoch_1.pt", std::ios::binary | std::ios::trunc) << bytes;

  trainers::Trainer(cfg, options(out, true)).run();
  EXPECT_TRUE(fs::exists(out + "/ckpt/adapt_final.pt"));
  const std::string log = read_file_bytes(out + "/log.txt");
  EXPECT_NE(log.find("the checkpoint is corrupted"), std::string::npos) << log;
  EXPECT_NE(log.find("resuming from the newest intact checkpoint, " + out + "/ckpt/pretrain_epoch_1.pt"),
            std::string::npos)
      << log;
  std::vector<int64_t> steps;
  for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl"))
    if (r["kind"] == "step") steps.push_back(r["step"].get<int64_t>());
  EXPECT_EQ(steps, (std::vector<int64_t>{1, 2, 3, 4, 5, 6})) << "Stage II ran again from its start, once";

  // With every checkpoint damaged the resume stops, naming the file.
  for (const auto& e : fs::directory_iterator(out + "/ckpt"))
    if (e.path().extension() == ".pt") std::ofstream(e.path(), std::ios::trunc) << "x";
  STAL3D_EXPECT_THROWS_WITH(trainers::Trainer(cfg, options(out, true)).run(), "reads back intact");
}

// A run killed after Stage I's last epoch checkpoint but before pretrain_final.pt resumes: the
// final file is that epoch's checkpoint. And one process per run folder.
TEST(TrainerRun, AResumeBeforeTheStagesFinalFileWritesItAndOneProcessHoldsTheFolder) {
  const config::ExperimentConfig cfg = experiment("stal3d", short_stal3d());
  const std::string out = fresh_dir("final_file");
  trainers::Trainer(cfg, options(out)).run();
  for (const auto& e : fs::directory_iterator(out + "/ckpt")) {
    const std::string f = e.path().filename().string();
    if (f == "pretrain_final.pt" || f.rfind("adapt_", 0) == 0) fs::remove(e.path());
  }
  std::ofstream(out + "/ckpt/latest.txt", std::ios::trunc) << "pretrain_epoch_1.pt\n";

  {
    // Another process holds the folder (a second open file description conflicts like one).
    trainers::RunLock holder(out);
    STAL3D_EXPECT_THROWS_WITH(trainers::Trainer(cfg, options(out, true)).run(),
                              "is in use by another stal3d train (pid " + std::to_string(::getpid()));
  }
  // The holder is gone; its lock file stays behind, and does not block.
  ASSERT_TRUE(fs::exists(trainers::RunLock::file_of(out)));
  trainers::Trainer(cfg, options(out, true)).run();
  EXPECT_EQ(read_file_bytes(out + "/ckpt/pretrain_final.pt"), read_file_bytes(out + "/ckpt/pretrain_epoch_1.pt"));
  EXPECT_TRUE(fs::exists(out + "/ckpt/adapt_final.pt"));
  EXPECT_NE(read_file_bytes(out + "/log.txt").find("pretrain_final.pt was missing; written from"), std::string::npos);
}

TEST(TrainerRun, EmptyPseudoLabelsStillTrain) {
  const std::string out = fresh_dir("empty");
  // A threshold above every score: every target frame has zero boxes (all anchors background).
  std::vector<std::string> extra = {"adapt.epochs=1", "adapt.batch_size=2", "adapt.pseudo_label.threshold_rule=fixed",
                                    "adapt.pseudo_label.pos_thresh=[1.0]",
                                    "adapt.pseudo_label.neg_thresh=[1.0]", "pretrain.epochs=1",
                                    "pretrain.batch_size=2"};
  const config::ExperimentConfig cfg = experiment("st", extra);
  trainers::Trainer(cfg, options(out)).run();
  const trainers::RoundFile round = trainers::read_round_file(out + "/ps_label/round_0.json");
  for (const auto& [id, boxes] : round.labels) EXPECT_TRUE(boxes.empty()) << id;
  int64_t adapt_steps = 0;
  for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl"))
    adapt_steps += r["kind"] == "step" && r["stage"] == "adapt";
  EXPECT_EQ(adapt_steps, 2);
}

// The callbacks a caller passes: on_pass_timed gets every domain pass (Stage I's unprefixed, then
// Stage II's source and target passes) with its stage times, on_step every step count, and what
// on_step throws ends the run at that step.
TEST(TrainerRun, CallbacksSeeEveryPassAndStepAndCanStopTheRun) {
  const std::string out = fresh_dir("callbacks");
  const config::ExperimentConfig cfg = experiment("stal3d", short_stal3d());
  trainers::TrainerOptions o = options(out);
  std::vector<std::string> passes;
  std::vector<int64_t> steps;
  o.on_pass_timed = [&](const std::string& pass, const nn::StageTimes& t, int64_t voxels) {
    passes.push_back(pass);
    EXPECT_FALSE(t.forward.empty()) << pass;
    EXPECT_FALSE(t.backward.empty()) << pass;
    EXPECT_GT(voxels, 0) << pass;
  };
  o.on_step = [&](int64_t taken) {
    steps.push_back(taken);
    if (taken == 3) throw trainers::SimulatedCrash("stop");
  };
  EXPECT_THROW(trainers::Trainer(cfg, o).run(), trainers::SimulatedCrash);
  // 4 source frames in batches of 2: two Stage-I steps, then one Stage-II step of both domains.
  EXPECT_EQ(passes, (std::vector<std::string>{"", "", "src/", "tgt/"}));
  EXPECT_EQ(steps, (std::vector<int64_t>{1, 2, 3}));
  int64_t logged = 0;
  for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl")) logged += r["kind"] == "step";
  EXPECT_EQ(logged, 3) << "the step the callback stopped was recorded before it threw";
}

// A method the embedding code brings: it trains one scalar towards 0 with its own loss (weighted
// 0.5, logged as "probe_loss"), and counts what the Trainer calls.
class ProbeMethod : public trainers::AdaptationMethod {
 public:
  std::string name() const override { return "probe"; }
  std::vector<at::Tensor> parameters() const override { return {p}; }
  void start_adaptation(nn::Detector&, nn::LossComposer& losses) override {
    ++starts;
    losses.set_method_weight(name(), 0.5);
  }
  void on_round(int64_t round) override { rounds.push_back(round); }
  trainers::MethodLoss loss(const trainers::DomainPass& pass) override {
    ++(pass.target ? target_passes : source_passes);
    return {p * p, {{"probe", p.item<double>()}}, "probe_loss"};
  }
  at::Tensor p = at::full({}, 3.0).requires_grad_(true);
  int starts = 0, source_passes = 0, target_passes = 0;
  std::vector<int64_t> rounds;
};

TEST(TrainerRun, AMethodOfTheEmbeddingCodeJoinsStageTwo) {
  const std::string out = fresh_dir("extra_method");
  const config::ExperimentConfig cfg = experiment("stal3d", short_stal3d());
  trainers::TrainerOptions o = options(out);
  ProbeMethod* probe = nullptr;
  o.extra_methods = [&](const config::ExperimentConfig&) {
    trainers::AdaptationMethods m;
    m.push_back(std::make_unique<ProbeMethod>());
    probe = static_cast<ProbeMethod*>(m.back().get());
    return m;
  };
  trainers::Trainer trainer(cfg, o);
  trainer.run();
  ASSERT_NE(probe, nullptr);
  EXPECT_EQ(probe->starts, 1);
  int64_t steps = 0, logged = 0;
  std::vector<int64_t> rounds;
  for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl")) {
    if (r["kind"] == "round") rounds.push_back(r["round"].get<int64_t>());
    if (r["kind"] != "step" || r["stage"] != "adapt") continue;
    ++steps;
    logged += r.contains("loss/src/probe") && r.contains("loss/tgt/probe");
    // The loss is logged as it enters the total: weighed by the method's 0.5, the value p^2 of the
    // p logged beside it (p moves only at the optimizer step, after both passes).
    for (const char* d : {"src", "tgt"}) {
      const double p = r.value("loss/" + std::string(d) + "/probe", 0.0);
      EXPECT_NEAR(r.value("loss/" + std::string(d) + "/probe_loss", -1.0), 0.5 * p * p, 1e-5 * (1 + p * p)) << d;
    }
  }
  EXPECT_EQ(probe->rounds, rounds) << "every pseudo-label round, in order";
  EXPECT_FALSE(rounds.empty());
  EXPECT_EQ(probe->source_passes, steps);
  EXPECT_EQ(probe->target_passes, steps);
  EXPECT_EQ(logged, steps);
  EXPECT_LT(std::abs(probe->p.item<double>()), 3.0) << "its parameter is in the optimizer";
}

// Records what Stage II feeds it: each pass's frames, and for source batches the sum of their
// (augmented) labels, which no model changes; target labels are pseudo-labels, so only their frames.
class StreamProbe : public trainers::AdaptationMethod {
 public:
  std::string name() const override { return "stream_probe"; }
  trainers::MethodLoss loss(const trainers::DomainPass& pass) override {
    std::string line = pass.target ? "tgt" : "src";
    for (const std::string& f : pass.batch.frame_ids) line += " " + f;
    if (!pass.target) line += " boxes " + std::to_string(pass.batch.gt_boxes.sum().item<double>());
    seen.push_back(line);
    return {};
  }
  std::vector<std::string> seen;
};

struct StreamRun {
  std::vector<std::string> stage_two;  // StreamProbe's lines
  std::vector<at::Tensor> stage_one;   // the Stage-I weights
};

StreamRun run_for_streams(const std::string& name, std::vector<std::string> seeds) {
  const std::string out = fresh_dir(name);
  std::vector<std::string> extra = short_stal3d();
  extra.insert(extra.end(), seeds.begin(), seeds.end());
  const config::ExperimentConfig cfg = experiment("stal3d", extra);
  trainers::TrainerOptions o = options(out);
  StreamProbe* probe = nullptr;
  o.extra_methods = [&probe](const config::ExperimentConfig&) {
    trainers::AdaptationMethods m;
    m.push_back(std::make_unique<StreamProbe>());
    probe = static_cast<StreamProbe*>(m.back().get());
    return m;
  };
  trainers::Trainer trainer(cfg, o);
  trainer.run();
  StreamRun r;
  r.stage_two = probe->seen;
  r.stage_one = final_weights(cfg, out + "/ckpt/pretrain_final.pt");
  return r;
}

bool same_weights(const std::vector<at::Tensor>& a, const std::vector<at::Tensor>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (!a[i].equal(b[i])) return false;
  return true;
}

// `seed` draws the weights, `data_seed` the batches: two runs with one data seed see the same frames
// in the same order with the same augmentations whatever their seeds, another data seed changes
// them in both stages, and without a data seed the seed is the data seed.
TEST(TrainerRun, TheDataSeedAloneDrawsTheBatches) {
  const StreamRun a = run_for_streams("streams_a", {"seed=0", "data_seed=7"});
  const StreamRun b = run_for_streams("streams_b", {"seed=1", "data_seed=7"});
  const StreamRun c = run_for_streams("streams_c", {"seed=0", "data_seed=8"});
  const StreamRun d = run_for_streams("streams_d", {"seed=7"});
  ASSERT_EQ(a.stage_two.size(), 2u * 2u * 2u);  // 2 epochs of 2 steps, a source and a target pass each
  EXPECT_EQ(a.stage_two, b.stage_two) << "the weights' seed changed the data";
  EXPECT_NE(a.stage_two, c.stage_two) << "Stage II ignored the data seed";
  EXPECT_EQ(a.stage_two, d.stage_two) << "without data_seed, the seed draws the data";
  EXPECT_FALSE(same_weights(a.stage_one, b.stage_one)) << "the seed no longer draws the weights";
  EXPECT_FALSE(same_weights(a.stage_one, c.stage_one)) << "Stage I ignored the data seed";
}

TEST(TrainerRun, NonFiniteLossStopsNamingTheStepAndKeepsTheLastCheckpoint) {
  const std::string out = fresh_dir("nan");
  // A source weight beyond float range turns the (float32) source terms into inf at the first step of Stage II.
  std::vector<std::string> extra = {"pretrain.epochs=1", "pretrain.batch_size=2", "adapt.epochs=1",
                                    "adapt.batch_size=2", "adapt.source.weight=1e39"};
  const config::ExperimentConfig cfg = experiment("st_source_label", extra);
  STAL3D_EXPECT_THROWS_WITH(trainers::Trainer(cfg, options(out)).run(), "step 3: non-finite loss term src/");
  STAL3D_EXPECT_THROWS_WITH(trainers::Trainer(cfg, options(out, true)).run(), "pretrain_epoch_1.pt");
  EXPECT_TRUE(fs::exists(out + "/ckpt/pretrain_epoch_1.pt"));
  EXPECT_FALSE(fs::exists(out + "/ckpt/adapt_final.pt"));
}

// The quantile rule: each round keeps the top share of its own candidates as positives and drops
// the bottom share, and records the thresholds it used; first_round freezes round 0's.
TEST(TrainerRun, QuantileThresholdsFollowTheRoundsCandidates) {
  for (const char* from : {"each_round", "first_round"}) {
    SCOPED_TRACE(from);
    const std::string out = fresh_dir(std::string("quantile_") + from);
    std::vector<std::string> extra = {"pretrain.epochs=1", "pretrain.batch_size=2", "adapt.epochs=2",
                                      "adapt.batch_size=2", "adapt.pseudo_label.interval=1",
                                      "adapt.pseudo_label.threshold_rule=quantile",
                                      "adapt.pseudo_label.pos_quantile=[0.7]", "adapt.pseudo_label.neg_quantile=[0.3]",
                                      std::string("adapt.pseudo_label.quantile_from=") + from};
    trainers::Trainer(experiment("st", extra), options(out)).run();
    std::vector<nlohmann::json> rounds;
    for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl"))
      if (r["kind"] == "round") rounds.push_back(r);
    ASSERT_EQ(rounds.size(), 2u);
    // Round 0 is taken as is: its positives and dropped boxes are the top and bottom 30 % of the
    // candidates (per class; up to one box per class either way at the interpolated edges).
    const double candidates = rounds[0]["pseudo/candidates"].get<double>();
    const double positive = rounds[0]["pseudo/fresh_positive"].get<double>();
    const double kept = positive + rounds[0]["pseudo/fresh_ignored"].get<double>();
    ASSERT_GE(candidates, 10) << "the tiny model must detect something for this test to mean anything";
    EXPECT_NEAR(positive, 0.3 * candidates, 3.0);
    EXPECT_NEAR(candidates - kept, 0.3 * candidates, 3.0);
    const trainers::RoundFile r0 = trainers::read_round_file(out + "/ps_label/round_0.json");
    const trainers::RoundFile r1 = trainers::read_round_file(out + "/ps_label/round_1.json");
    ASSERT_TRUE(r0.thresholds && r1.thresholds);
    EXPECT_EQ(r0.thresholds->pos, rounds[0]["thresholds"]["pos"].get<std::vector<double>>());
    if (std::string(from) == "first_round") {
      EXPECT_EQ(r1.thresholds->pos, r0.thresholds->pos);
    }
  }
}

// The source_precision rule: before round 0 the Stage-I weights label the source val split once;
// every round uses those thresholds (a calibrated class at the precision asked for, the others at
// the fixed values), and a resumed run reads them back instead of calibrating again.
TEST(TrainerRun, SourcePrecisionThresholdsAreCalibratedOnceAndKeptOnResume) {
  const std::string out = fresh_dir("source_precision");
  const std::vector<std::string> extra = {"pretrain.epochs=1", "pretrain.batch_size=2", "adapt.epochs=2",
                                          "adapt.batch_size=2", "adapt.pseudo_label.interval=1",
                                          "adapt.pseudo_label.threshold_rule=source_precision",
                                          "adapt.pseudo_label.pos_precision=[0.2]",
                                          "adapt.pseudo_label.neg_precision=[0.05]",
                                          // A 1-epoch model on 4 frames is never right at 0.7.
                                          "adapt.pseudo_label.calibration_iou=[0.1]"};
  const config::ExperimentConfig cfg = experiment("st", extra);
  // Killed in the second adaptation epoch (2 Stage-I steps + 2 of epoch 1 + 1), after round 1.
  EXPECT_THROW(trainers::Trainer(cfg, options(out, false, 5)).run(), trainers::SimulatedCrash);
  ASSERT_TRUE(fs::exists(out + "/ps_label/round_1.json")) << "the crash must come after round 1";
  trainers::Trainer(cfg, options(out, true)).run();

  std::vector<nlohmann::json> calibrations, rounds;
  for (const nlohmann::json& r : trainers::read_metrics(out + "/metrics.jsonl")) {
    if (r["kind"] == "calibration") calibrations.push_back(r);
    if (r["kind"] == "round") rounds.push_back(r);
  }
  ASSERT_EQ(calibrations.size(), 1u) << "calibrated once, not again on resume";
  ASSERT_EQ(rounds.size(), 2u);
  const nlohmann::json& c = calibrations[0];
  EXPECT_LT(c["step"].get<int64_t>(), rounds[0]["step"].get<int64_t>() + 1);
  const auto pos = c["thresholds"]["pos"].get<std::vector<double>>();
  const auto neg = c["thresholds"]["neg"].get<std::vector<double>>();
  ASSERT_EQ(pos.size(), 3u);
  EXPECT_GT(c["frames"].get<int64_t>(), 0);
  const std::vector<std::string> names = {"Car", "Pedestrian", "Cyclist"};
  for (size_t k = 0; k < names.size(); ++k) {
    SCOPED_TRACE(names[k]);
    const nlohmann::json& d = c["details"][names[k]];
    if (d["pos"].is_object()) {
      EXPECT_DOUBLE_EQ(pos[k], d["pos"]["score"].get<double>());
      EXPECT_GE(d["pos"]["precision"].get<double>(), 0.2);
    } else {
      EXPECT_DOUBLE_EQ(pos[k], cfg.adapt.pseudo_label.pos_thresh.at(k)) << "the fixed value";
    }
    EXPECT_LE(neg[k], pos[k]);
  }
  bool any_calibrated = false;
  for (const std::string& n : names) any_calibrated |= c["details"][n]["pos"].is_object();
  EXPECT_TRUE(any_calibrated) << "the tiny model reaches precision 0.2 on some class for this test to mean anything";
  EXPECT_EQ(c["details"]["iou"], nlohmann::json::array({0.1}));
  for (int64_t r : {0, 1}) {
    const trainers::RoundFile f = trainers::read_round_file(out + "/ps_label/round_" + std::to_string(r) + ".json");
    ASSERT_TRUE(f.thresholds);
    EXPECT_EQ(f.thresholds->pos, pos) << "round " << r;
    EXPECT_EQ(f.thresholds->neg, neg) << "round " << r;
  }
}

}  // namespace
}  // namespace stal3d::test

namespace stal3d::test {
namespace {

// DSNorm (ST3D++): the model part of a checkpoint is what `eval`, `infer` and `export` read, so it
// must carry the target domain's statistics, the ones the run evaluates and pseudo-labels with,
// whatever domain the last training step left live (the run's own resume state is the
// dsnorm_source / dsnorm_target extras next to it).
TEST(TrainerRun, DsnormCheckpointsCarryTheTargetStatisticsInTheModel) {
  const std::string out = fresh_dir("dsnorm_eval");
  const config::ExperimentConfig cfg = experiment("st3d_pp", short_stal3d());
  ASSERT_TRUE(cfg.adapt.dsnorm);
  trainers::Trainer(cfg, options(out)).run();
  nn::SecondIoU model(cfg.model.model);
  nn::DomainBatchNorm layers(*model);
  std::map<std::string, at::Tensor> extras;
  for (const auto& [domain, prefix] : {std::pair{nn::Domain::kSource, "dsnorm_source/"}, {nn::Domain::kTarget, "dsnorm_target/"}})
    for (const auto& item : layers.statistics(domain)) extras[prefix + item.key()] = item.value().clone();
  for (const char* file : {"adapt_epoch_1.pt", "adapt_final.pt"}) {
    SCOPED_TRACE(file);
    trainers::CheckpointParts parts;
    parts.model = model.get();
    parts.tensors = &extras;
    trainers::load_checkpoint(out + "/ckpt/" + file, parts);
    const auto buffers = model->named_buffers();
    int64_t compared = 0, differ_from_source = 0;
    for (const auto& item : layers.statistics(nn::Domain::kTarget)) {
      if (item.key().find("num_batches_tracked") != std::string::npos) continue;
      const at::Tensor& live = buffers[item.key()];
      EXPECT_TRUE(at::equal(live, extras.at("dsnorm_target/" + item.key()))) << item.key();
      differ_from_source += !at::equal(live, extras.at("dsnorm_source/" + item.key()));
      ++compared;
    }
    EXPECT_GT(compared, 10);
    EXPECT_GT(differ_from_source, 0) << "the domains' statistics differ, so the test tells them apart";
  }
  fs::remove_all(out);
}

}  // namespace
}  // namespace stal3d::test
