// `stal3d train --nproc 2` end to end on tiny simulated data (STAL3D: pseudo-labels, BS-AL, SFM):
// the two ranks' round file equals the one-process one, the weights after the adaptation equal a
// one-process run that accumulates the same two micro-batches per step (and differ from one that
// does not), the replicas agree; a rank killed mid-run stops the job with an error naming it, and
// the job resumes from its last checkpoint.

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "distributed/net_sockets.h"
#include "distributed/spawn.h"
#include "stal3d/config/config_loader.h"
#include "stal3d/config/experiment_config.h"
#include "stal3d/modules/detectors/second_iou.h"
#include "stal3d/trainers/checkpoint/checkpoint.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/trainers/pseudo_label/round_file.h"
#include "stal3d/trainers/trainer.h"
#include "support.h"
#include "trainers/trainer_test_data.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("stal3d_dist_trainer_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

config::ExperimentConfig experiment(const std::string& name, const std::vector<std::string>& extra) {
  std::vector<std::string> o = tiny_overrides();
  o.insert(o.end(), extra.begin(), extra.end());
  return config::load_experiment_config(source_path("configs/experiments/" + name + ".json"), o);
}

void train_here(const std::string& name, const std::vector<std::string>& extra, const std::string& out) {
  trainers::TrainerOptions t;
  t.output_dir = out;
  t.progress = false;
  trainers::Trainer(experiment(name, extra), t).run();
}

// The Stage-I weights every adaptation below starts from (once per test process).
const std::string& pretrained() {
  static const std::string ckpt = [] {
    const std::string out = fresh_dir("pretrain");
    train_here("source_only", {"pretrain.epochs=1", "pretrain.batch_size=2"}, out);
    return out + "/ckpt/pretrain_final.pt";
  }();
  return ckpt;
}

std::vector<std::string> adapt_overrides(const std::vector<std::string>& extra) {
  std::vector<std::string> o = {"adapt.init_checkpoint=" + pretrained(), "adapt.epochs=1", "adapt.batch_size=1",
                                "adapt.pseudo_label.pos_thresh=[0.1]", "adapt.pseudo_label.neg_thresh=[0.05]"};
  o.insert(o.end(), extra.begin(), extra.end());
  return o;
}

std::string quote(const std::string& s) { return "'" + s + "'"; }

// Runs the CLI from the source tree (as a user does); returns its exit status, output in `log`.
int train_cli(const std::string& flags, const std::vector<std::string>& sets, const std::string& out,
              const std::string& log, const std::string& env = "") {
  std::string cmd = "cd " + quote(STAL3D_SOURCE_DIR) + " && " + env + " timeout 300 " + quote(STAL3D_CLI) +
                    " --threads 2 train --no-progress " + flags +
                    " --config " + quote(source_path("configs/experiments/stal3d.json")) + " --output " + quote(out);
  for (const std::string& s : tiny_overrides()) cmd += " --set " + quote(s);
  for (const std::string& s : sets) cmd += " --set " + quote(s);
  cmd += " > " + quote(log) + " 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<at::Tensor> parameters(const std::string& ckpt) {
  nn::SecondIoU model(experiment("stal3d", {}).model.model);
  trainers::load_model_weights(ckpt, *model);
  std::vector<at::Tensor> w;
  for (const auto& p : model->named_parameters()) w.push_back(p.value().detach().clone().reshape({-1}));
  return w;
}

// || (a - start) - (b - start) || / || b - start ||: how far apart two runs' updates are.
double update_gap(const std::vector<at::Tensor>& a, const std::vector<at::Tensor>& b,
                  const std::vector<at::Tensor>& start) {
  EXPECT_EQ(a.size(), b.size());
  const at::Tensor s = at::cat(start).to(at::kDouble);
  const at::Tensor da = at::cat(a).to(at::kDouble) - s, db = at::cat(b).to(at::kDouble) - s;
  return ((da - db).norm() / db.norm()).item<double>();
}

std::vector<nlohmann::json> steps_of(const std::string& run) {
  std::vector<nlohmann::json> out;
  for (const nlohmann::json& line : trainers::read_metrics(run + "/metrics.jsonl")) {
    if (line.value("kind", "") == "step") out.push_back(line);
  }
  return out;
}

TEST(DistributedTrainer, TwoRanksEqualOneProcessAccumulatingTheirMicroBatches) {
  const std::string dist = fresh_dir("two_ranks"), acc = fresh_dir("accumulate"), plain = fresh_dir("plain");
  ASSERT_EQ(train_cli("--nproc 2", adapt_overrides({}), dist, dist + ".log"), 0) << read_text(dist + ".log");
  train_here("stal3d", adapt_overrides({"adapt.accumulate_steps=2"}), acc);
  train_here("stal3d", adapt_overrides({}), plain);
  const std::string log = read_text(dist + ".log");
  EXPECT_NE(log.find("launching 2 ranks (rendezvous: a private file store"), std::string::npos) << log;
  EXPECT_NE(log.find("data-parallel: 2 ranks"), std::string::npos) << log;

  // The round: each rank labelled half of the target split, rank 0 merged the shares.
  const trainers::RoundFile d = trainers::read_round_file(dist + "/ps_label/round_0.json");
  const trainers::RoundFile a = trainers::read_round_file(acc + "/ps_label/round_0.json");
  ASSERT_EQ(d.labels.size(), a.labels.size());
  int64_t boxes = 0;
  for (const auto& [id, p] : a.labels) {
    ASSERT_TRUE(d.labels.count(id)) << id;
    const trainers::PseudoBoxes& q = d.labels.at(id);
    ASSERT_EQ(q.size(), p.size()) << id;
    boxes += p.size();
    if (p.empty()) continue;
    EXPECT_TRUE(at::equal(q.boxes, p.boxes)) << id;  // the same batches: the same predictions
    EXPECT_TRUE(at::equal(q.classes, p.classes)) << id;
    EXPECT_TRUE(at::equal(q.scores, p.scores)) << id;
  }
  EXPECT_GT(boxes, 0) << "the comparison needs pseudo-labels to compare";

  // The first step starts from the same weights on the same micro-batches: its loss terms and the
  // norm of the averaged gradient agree to float rounding. Later steps agree as closely as float
  // rounding, amplified by Adam's normalisation, allows.
  const std::vector<nlohmann::json> sd = steps_of(dist), sa = steps_of(acc);
  ASSERT_EQ(sd.size(), 2u);
  ASSERT_EQ(sa.size(), 2u);
  for (const auto& [key, value] : sa[0].items()) {
    // Wall times and the processes' resident sets differ.
    if (!value.is_number_float() || key.rfind("time/", 0) == 0 || key.rfind("mem/", 0) == 0) continue;
    const double x = value.get<double>(), y = sd[0].at(key).get<double>();
    EXPECT_NEAR(y, x, 1e-5 * std::max(1.0, std::abs(x))) << key;
  }
  EXPECT_NEAR(sd[1]["grad_norm"].get<double>(), sa[1]["grad_norm"].get<double>(), 1e-4 * sa[1]["grad_norm"].get<double>());

  // The weights: the two runs' updates coincide up to that rounding; the control moved elsewhere.
  const std::vector<at::Tensor> start = parameters(pretrained()), wd = parameters(dist + "/ckpt/adapt_final.pt");
  const double same = update_gap(wd, parameters(acc + "/ckpt/adapt_final.pt"), start);
  const double other = update_gap(wd, parameters(plain + "/ckpt/adapt_final.pt"), start);
  std::cerr << "update gap: accumulation " << same << ", plain " << other << "\n";
  EXPECT_LT(same, 0.01);
  EXPECT_GT(other, 0.3) << "the control must differ, else the check has no teeth";

  // The replicas agreed bit for bit; the metrics carry the all-reduce figures.
  int64_t dist_lines = 0;
  for (const nlohmann::json& line : trainers::read_metrics(dist + "/metrics.jsonl")) {
    if (line.value("kind", "") != "dist") continue;
    ++dist_lines;
    EXPECT_EQ(line["dist/replica_divergence"].get<double>(), 0.0);
  }
  EXPECT_EQ(dist_lines, 1);
  for (const nlohmann::json& line : sd) EXPECT_GT(line["dist/allreduce_bytes"].get<int64_t>(), 1000000);
}

// Stage I and II in one job (rank 1 starts Stage II from the weights rank 0 just wrote); rank 1 is
// killed in the second adaptation epoch.
TEST(DistributedTrainer, AKilledRankStopsTheJobWithAnErrorAndTheJobResumes) {
  const std::string out = fresh_dir("killed");
  const std::vector<std::string> sets = {"pretrain.epochs=1", "pretrain.batch_size=1", "adapt.epochs=2",
                                         "adapt.batch_size=1", "adapt.pseudo_label.pos_thresh=[0.1]",
                                         "adapt.pseudo_label.neg_thresh=[0.05]"};
  const auto t0 = std::chrono::steady_clock::now();
  // 2 pretrain steps + 2 per adaptation epoch: the 5th step is the first of adaptation epoch 2.
  const int code = train_cli("--nproc 2", sets, out, out + ".log",
                             "STAL3D_TEST_CRASH_RANK=1 STAL3D_TEST_CRASH_AFTER_STEPS=5 STAL3D_DIST_TIMEOUT=60");
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string log = read_text(out + ".log");
  EXPECT_NE(code, 0) << log;
  EXPECT_NE(code, 124) << "timed out: a rank hung\n" << log;
  EXPECT_NE(log.find("pretrain done: 2 steps"), std::string::npos) << log;
  EXPECT_NE(log.find("rank 1 exited with status 1"), std::string::npos) << log;
  EXPECT_NE(log.find("rank 0: distributed"), std::string::npos) << "rank 0 must name the failed collective\n" << log;
  EXPECT_NE(log.find("rerun with --resume"), std::string::npos) << log;
  EXPECT_LT(seconds, 200.0);
  ASSERT_TRUE(fs::exists(out + "/ckpt/adapt_epoch_1.pt")) << log;

  ASSERT_EQ(train_cli("--nproc 2 --resume", sets, out, out + ".resume.log"), 0) << read_text(out + ".resume.log");
  const std::string resumed = read_text(out + ".resume.log");
  EXPECT_NE(resumed.find("resumed adapt after epoch 1"), std::string::npos) << resumed;
  EXPECT_TRUE(fs::exists(out + "/report.json"));
}

// The ranks of `--nproc` meet in a private file store and talk over loopback, so while
// the job runs none of its processes has a TCP socket (listening or connected) on an address another
// machine could reach.
TEST(DistributedTrainer, LocalRanksListenOnLoopbackOnly) {
  const std::string out = fresh_dir("loopback");
  std::string cmd = "cd " + quote(STAL3D_SOURCE_DIR) + " && exec " + quote(STAL3D_CLI) +
                    " --threads 2 train --no-progress --nproc 2 --config " +
                    quote(source_path("configs/experiments/stal3d.json")) + " --output " + quote(out);
  for (const std::string& s : tiny_overrides()) cmd += " --set " + quote(s);
  for (const std::string& s : adapt_overrides({})) cmd += " --set " + quote(s);
  cmd += " > " + quote(out + ".log") + " 2>&1";
  const pid_t launcher = spawn({"/bin/sh", "-c", cmd}, {});
  std::vector<TcpSocket> seen;
  int status = -1;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(300);
  while (std::chrono::steady_clock::now() < deadline) {
    if (::waitpid(launcher, &status, WNOHANG) == launcher) break;
    std::vector<int> pids = children_of(launcher);
    pids.push_back(launcher);
    for (const TcpSocket& l : tcp_sockets(pids)) seen.push_back(l);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << read_text(out + ".log");
  EXPECT_FALSE(seen.empty()) << "the check has teeth: the ranks' Gloo connections must show up";
  for (const TcpSocket& l : seen) {
    EXPECT_TRUE(l.loopback()) << "a rank had a " << (l.listening ? "listening" : "connected") << " socket on "
                              << l.address << ":" << l.port;
  }
  const std::string log = read_text(out + ".log");
  EXPECT_NE(log.find("private file store"), std::string::npos) << log;
}

}  // namespace
}  // namespace stal3d::test
