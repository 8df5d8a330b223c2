// The c10d collectives on two real processes over loopback: broadcast makes the replicas equal,
// averaged gradients reproduce a one-process run of the same global batch (including a parameter
// only one rank uses and one that nobody uses), the small reductions and the string exchange
// return what each rank gave, and a rank that dies makes the other stop with an error instead of
// hanging. Options are validated.

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "distributed/spawn.h"
#include "distributed/toy_problem.h"
#include "stal3d/trainers/distributed/dist_options.h"
#include "stal3d/trainers/distributed/local_launcher.h"
#include "support.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("stal3d_dist_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

const std::string kToken = "the-test-job's-secret";

// Starts ranks 0 and 1 of `scenario` as a multi-machine job on loopback (the authenticated store),
// and, when `stranger_token` is given, a third process that tries to join the store with it while
// the job runs; returns the exit statuses (-1 = still running at the deadline), the stranger's last.
std::vector<int> run_pair(const std::string& scenario, const std::string& dir, double deadline_s,
                          const std::optional<std::string>& stranger_token = std::nullopt) {
  const int port = trainers::dist::free_local_port();
  const std::vector<std::string> job = {"WORLD_SIZE=2", "MASTER_ADDR=127.0.0.1", "MASTER_PORT=" + std::to_string(port)};
  std::vector<pid_t> pids;
  for (int r = 0; r < 2; ++r) {
    std::vector<std::string> env = job;
    env.insert(env.end(), {"RANK=" + std::to_string(r), "STAL3D_DIST_TOKEN=" + kToken});
    pids.push_back(spawn({STAL3D_DIST_WORKER, scenario, dir}, env));
  }
  if (stranger_token) {
    std::vector<std::string> env = job;
    env.push_back("RANK=1");
    // unsetenv is not spawn's business: an empty value is "no token".
    env.push_back("STAL3D_DIST_TOKEN=" + *stranger_token);
    pids.push_back(spawn({STAL3D_DIST_WORKER, "probe", dir}, env));
  }
  std::vector<int> codes;
  for (pid_t p : pids) codes.push_back(wait_for(p, deadline_s));
  return codes;
}

std::vector<float> read_floats(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<float> v;
  float x;
  while (in.read(reinterpret_cast<char*>(&x), sizeof(x))) v.push_back(x);
  return v;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(ProcessGroup, AveragedGradientsReproduceOneProcessOnTheGlobalBatch) {
  const std::string dir = fresh_dir("sync");
  const std::vector<int> codes = run_pair("sync", dir, 120);
  ASSERT_EQ(codes, (std::vector<int>{0, 0}));

  const std::vector<float> r0 = read_floats(dir + "/rank0.bin"), r1 = read_floats(dir + "/rank1.bin");
  ASSERT_FALSE(r0.empty());
  EXPECT_EQ(r0, r1) << "the replicas must be bit-identical";

  std::vector<float> ref;
  for (const at::Tensor& t : toy::reference(2)) {
    for (int64_t i = 0; i < t.numel(); ++i) ref.push_back(t.reshape({-1})[i].item<float>());
  }
  ASSERT_EQ(ref.size(), r0.size());
  double worst = 0;
  for (size_t i = 0; i < ref.size(); ++i) worst = std::max(worst, std::abs(static_cast<double>(ref[i] - r0[i])));
  EXPECT_LT(worst, 1e-5);

  // The check has teeth: rank 0's data alone (a one-rank run) ends elsewhere.
  std::vector<float> alone;
  for (const at::Tensor& t : toy::reference(1)) {
    for (int64_t i = 0; i < t.numel(); ++i) alone.push_back(t.reshape({-1})[i].item<float>());
  }
  double gap = 0;
  for (size_t i = 0; i < alone.size(); ++i) gap = std::max(gap, std::abs(static_cast<double>(alone[i] - r0[i])));
  EXPECT_GT(gap, 1e-3);

  for (int r = 0; r < 2; ++r) {
    const std::string t = read_text(dir + "/rank" + std::to_string(r) + ".txt");
    EXPECT_NE(t.find("rank-0-says-hi\nrank-1-says-hi\n"), std::string::npos) << t;
    EXPECT_NE(t.find("sum 1\n"), std::string::npos) << t;  // 0 + 1
    EXPECT_NE(t.find("max 1\n"), std::string::npos) << t;
    EXPECT_NE(t.find("min 0\n"), std::string::npos) << t;
    EXPECT_NE(t.find("unused_grad_defined 0\n"), std::string::npos) << t;
  }
}

// DSNorm keeps the inactive domain's statistics outside the model's buffers; before labelling,
// evaluation and checkpoints they are averaged over the ranks like the live ones.
TEST(ProcessGroup, DsnormsHeldStatisticsAreAveragedOverTheRanks) {
  const std::string dir = fresh_dir("dsnorm");
  ASSERT_EQ(run_pair("dsnorm", dir, 120), (std::vector<int>{0, 0}));
  for (int r = 0; r < 2; ++r) {
    const std::vector<float> held = read_floats(dir + "/rank" + std::to_string(r) + ".held.bin");
    const std::vector<float> live = read_floats(dir + "/rank" + std::to_string(r) + ".live.bin");
    ASSERT_FALSE(held.empty());
    ASSERT_EQ(held.size(), live.size());
    for (float v : held) ASSERT_EQ(v, 1.5f) << "rank " << r << ": the mean of 1 and 2";
    for (float v : live) ASSERT_EQ(v, 10.0f * (r + 1)) << "the live set is the model's buffers, averaged with them";
  }
}

TEST(ProcessGroup, ADeadRankMakesTheOtherStopWithAnError) {
  const std::string dir = fresh_dir("crash");
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<int> codes = run_pair("crash", dir, 90);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(codes[1], 3) << "rank 1 dies on purpose";
  ASSERT_EQ(codes[0], 0) << "rank 0 must notice the dead peer (4 = it did not, -1 = it hung)";
  const std::string error = read_text(dir + "/rank0.error");
  EXPECT_NE(error.find("distributed gradient all-reduce failed on rank 0 of 2"), std::string::npos) << error;
  EXPECT_LT(seconds, 60.0);
}

// A process without the job's secret, or with a wrong one, is refused by the store while
// the job runs, and the job ends exactly as it does alone.
TEST(ProcessGroup, StrangersAreRefusedAndTheJobGoesOn) {
  std::vector<float> ref;
  for (const at::Tensor& t : toy::reference(2)) {
    for (int64_t i = 0; i < t.numel(); ++i) ref.push_back(t.reshape({-1})[i].item<float>());
  }
  for (const std::string token : {"", "a wrong guess"}) {
    SCOPED_TRACE(token.empty() ? "no token" : "a wrong token");
    const std::string dir = fresh_dir(token.empty() ? "stranger_none" : "stranger_wrong");
    const std::vector<int> codes = run_pair("sync_stranger", dir, 120, token);
    ASSERT_EQ(codes, (std::vector<int>{0, 0, 0})) << "the ranks finish, the stranger is refused (4 = admitted)";
    const std::string refusal = read_text(dir + "/probe.error");
    EXPECT_NE(refusal.find("does not hold the job's secret"), std::string::npos) << refusal;
    const std::vector<float> r0 = read_floats(dir + "/rank0.bin"), r1 = read_floats(dir + "/rank1.bin");
    ASSERT_EQ(r0.size(), ref.size());
    EXPECT_EQ(r0, r1);
    double worst = 0;
    for (size_t i = 0; i < ref.size(); ++i) worst = std::max(worst, std::abs(static_cast<double>(ref[i] - r0[i])));
    EXPECT_LT(worst, 1e-5);
  }
}

TEST(ProcessGroup, ATamperedShareStopsTheExchangeNamingTheRank) {
  const std::string dir = fresh_dir("tamper");
  const std::vector<int> codes = run_pair("tamper", dir, 90);
  EXPECT_EQ(codes, (std::vector<int>{0, 0})) << "4 = rank 0 merged the forged share";
  const std::string error = read_text(dir + "/rank0.error");
  EXPECT_NE(error.find("the share of rank 1 under 'names' fails its check"), std::string::npos) << error;
}

TEST(DistOptions, ValidationNamesTheField) {
  trainers::dist::DistOptions o;
  o.world_size = 2;
  o.rank = 2;
  STAL3D_EXPECT_THROWS_WITH(trainers::dist::validate(o), "rank must be in [0, 2), got 2");
  o.rank = 0;
  o.master_port = 70000;
  STAL3D_EXPECT_THROWS_WITH(trainers::dist::validate(o), "master port must be in 1..65535, got 70000");
  o.master_port = 29500;
  o.timeout_s = 0;
  STAL3D_EXPECT_THROWS_WITH(trainers::dist::validate(o), "timeout must be > 0");
  o.timeout_s = 10;
  STAL3D_EXPECT_THROWS_WITH(trainers::dist::validate(o), "a multi-machine job needs a secret that every rank holds");
  o.token = "t";
  EXPECT_NO_THROW(trainers::dist::validate(o));
  o.token.clear();
  o.store_file = "/tmp/some/store";  // the ranks of one machine (--nproc)
  EXPECT_NO_THROW(trainers::dist::validate(o));
}

TEST(DistOptions, ReadsTheTorchrunEnvironment) {
  ::setenv("RANK", "1", 1);
  ::setenv("WORLD_SIZE", "3", 1);
  ::setenv("MASTER_ADDR", "10.0.0.7", 1);
  ::setenv("MASTER_PORT", "29611", 1);
  const trainers::dist::DistOptions o = trainers::dist::dist_options_from_env();
  EXPECT_EQ(o.rank, 1);
  EXPECT_EQ(o.world_size, 3);
  EXPECT_EQ(o.master_addr, "10.0.0.7");
  EXPECT_EQ(o.master_port, 29611);
  ::setenv("WORLD_SIZE", "three", 1);
  STAL3D_EXPECT_THROWS_WITH(trainers::dist::dist_options_from_env(), "WORLD_SIZE='three': expected an integer");
  for (const char* v : {"RANK", "WORLD_SIZE", "MASTER_ADDR", "MASTER_PORT"}) ::unsetenv(v);
}

}  // namespace
}  // namespace stal3d::test
