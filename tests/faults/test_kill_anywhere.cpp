// Kill anywhere: `stal3d train` (Stage I, then Stage II with pseudo-label rounds, memory
// bank, BS-AL, SFM and evaluations) is killed with SIGKILL at random moments and started again
// with --resume until it finishes; every trial must end with the weights and round files of an
// uninterrupted run. The moments are drawn at random over the run, so kills land in steps,
// checkpoint writes, rounds, evaluations and start-up alike. STAL3D_KILL_TRIALS / STAL3D_KILL_SEED change the
// number of trials (6) and the draw.

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>

#include "faults/train_process.h"
#include "support.h"
#include "test_files.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

TEST(KillAnywhere, EveryKilledAndResumedRunEndsWithTheWeightsOfAnUninterruptedOne) {
  const std::string root = fresh_temp_dir("stal3d_kill_anywhere");
  const std::string reference = root + "/reference";
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(wait_for(start_train(reference, false), 600), 0) << read_file_bytes(reference + ".log");
  const double full_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto ref_w = weights(reference + "/ckpt/adapt_final.pt");

  std::mt19937 rng(static_cast<uint32_t>(env_or("STAL3D_KILL_SEED", 2026)));
  // The first kills of a trial within 60 % of a whole run (a start from scratch is always killed,
  // a resumed one often, at any point of its remaining work); the later ones up to the whole run,
  // so a kill can also land at the very end.
  std::uniform_real_distribution<double> early(0.05, 0.6 * full_s), any(0.05, full_s);
  const int64_t trials = env_or("STAL3D_KILL_TRIALS", 6);
  int64_t kills = 0;
  for (int64_t t = 0; t < trials; ++t) {
    SCOPED_TRACE("trial " + std::to_string(t));
    const std::string out = root + "/trial" + std::to_string(t);
    int rc = -1;
    for (int attempt = 0; attempt < 60 && rc != 0; ++attempt) {
      const bool resume = fs::exists(out + "/ckpt/latest.txt");
      // wait_for SIGKILLs the process at its deadline and returns -1.
      rc = wait_for(start_train(out, resume), attempt < 3 ? early(rng) : attempt < 8 ? any(rng) : 600);
      if (rc == -1) ++kills;
      ASSERT_TRUE(rc == 0 || rc == -1) << "a start after a kill failed (exit " << rc << "):\n"
                                       << read_file_bytes(out + ".log");
    }
    ASSERT_EQ(rc, 0);
    ASSERT_TRUE(fs::exists(out + "/report.json"));
    const auto w = weights(out + "/ckpt/adapt_final.pt");
    ASSERT_EQ(w.size(), ref_w.size());
    for (size_t i = 0; i < w.size(); ++i) EXPECT_TRUE(at::equal(w[i], ref_w[i])) << "tensor " << i;
    for (const char* r : {"round_0.json", "round_1.json"})
      EXPECT_EQ(read_file_bytes(out + "/ps_label/" + r), read_file_bytes(reference + "/ps_label/" + r)) << r;
  }
  std::cout << "kill-anywhere: " << trials << " trials, " << kills << " SIGKILLs over runs of " << full_s
            << " s, every trial resumed to the uninterrupted weights\n";
  EXPECT_GE(kills, trials) << "the kills must land for this test to mean anything";
  fs::remove_all(root);
}

}  // namespace
}  // namespace stal3d::test
