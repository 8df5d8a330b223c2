// The run folder: what the writing rank creates and appends, what the other ranks leave alone,
// the refusal to overwrite a run, and a log whose writes fail (a full disk) that warns once.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "stal3d/trainers/run/run_folder.h"
#include "support.h"
#include "test_files.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

TEST(RunFolder, TheWriterCreatesAndAppendsTheOthersWriteNothing) {
  const std::string dir = fresh_temp_dir("stal3d_run_folder_writer");
  {
    trainers::RunFolder f(dir, /*writer=*/true, /*resume=*/false, {{"name", "x"}});
    for (const char* sub : {"ckpt", "ps_label", "eval", "plots"}) EXPECT_TRUE(fs::is_directory(dir + "/" + sub));
    EXPECT_EQ(nlohmann::json::parse(read_file_bytes(dir + "/config.json"))["name"], "x");
    testing::internal::CaptureStdout();
    f.say("first line");
    EXPECT_EQ(testing::internal::GetCapturedStdout(), "first line\n");
    f.append_metrics({{"kind", "step"}, {"step", 1}});
    f.append_metrics(nullptr);  // nothing
    const std::vector<nlohmann::json> m = f.metrics();
    ASSERT_EQ(m.size(), 1u);
    EXPECT_TRUE(m[0].contains("wall_time")) << "stamped when written";
  }
  EXPECT_EQ(read_file_bytes(dir + "/log.txt"), "first line\n");
  std::ofstream(dir + "/ckpt/latest.txt") << "pretrain_epoch_1.pt\n";
  STAL3D_EXPECT_THROWS_WITH(trainers::RunFolder(dir, true, false, {}), "already holds a run");
  EXPECT_NO_THROW(trainers::RunFolder(dir, true, true, {}));

  const std::string other = fresh_temp_dir("stal3d_run_folder_other_rank");
  trainers::RunFolder rank1(other, /*writer=*/false, false, {});
  testing::internal::CaptureStdout();
  rank1.say("not printed");
  rank1.append_metrics({{"kind", "step"}, {"step", 1}});
  EXPECT_EQ(testing::internal::GetCapturedStdout(), "");
  EXPECT_TRUE(fs::is_empty(other)) << "only the writing rank writes into the folder";
  EXPECT_EQ(rank1.path("ckpt/a.pt"), other + "/ckpt/a.pt");
}

TEST(RunFolder, AFailingLogWarnsOnceAndTheRunGoesOn) {
  const std::string dir = fresh_temp_dir("stal3d_run_folder_full_log");
  fs::create_symlink("/dev/full", dir + "/log.txt");  // every write fails with ENOSPC
  trainers::RunFolder f(dir, true, false, {});
  testing::internal::CaptureStderr();
  testing::internal::CaptureStdout();
  EXPECT_NO_THROW(f.say("one"));
  EXPECT_NO_THROW(f.say("two"));
  const std::string out = testing::internal::GetCapturedStdout(), err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(out, "one\ntwo\n") << "printing goes on";
  EXPECT_NE(err.find(dir + "/log.txt"), std::string::npos) << err;
  EXPECT_NE(err.find("No space left on device"), std::string::npos) << err;
  EXPECT_EQ(err.find("warning"), err.rfind("warning")) << "warned once: " << err;
}

}  // namespace
}  // namespace stal3d::test
