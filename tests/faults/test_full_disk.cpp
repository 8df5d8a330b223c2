// Full disk: `stal3d train` writing its run folder into a small tmpfs that fills up
// mid-run stops with an error naming the file it could not write and why, leaves no temporary
// files and no torn checkpoint behind, and once space is back `--resume` finishes from the last
// good checkpoint with the weights of an uninterrupted run. Needs root (it mounts the tmpfs);
// skipped elsewhere, saying so.

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>
#include <vector>

#include "faults/train_process.h"
#include "test_files.h"

namespace stal3d::test {
namespace {
namespace fs = std::filesystem;

// A tmpfs of `megabytes` at `dir`, unmounted when this goes out of scope.
class TmpfsMount {
 public:
  TmpfsMount(const std::string& dir, int megabytes) : dir_(dir) {
    fs::create_directories(dir);
    const std::string cmd = "mount -t tmpfs -o size=" + std::to_string(megabytes) + "m tmpfs " + quote(dir) + " 2>/dev/null";
    mounted_ = std::system(cmd.c_str()) == 0;
  }
  ~TmpfsMount() {
    if (mounted_) std::system(("umount -l " + quote(dir_)).c_str());
  }
  bool mounted() const { return mounted_; }

 private:
  std::string dir_;
  bool mounted_ = false;
};

// Writes zeros into `path` until the file system refuses; returns the errno it refused with.
int fill(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return errno;
  const std::vector<char> block(1 << 16, 0);
  int err = 0;
  while (err == 0) {
    if (std::fwrite(block.data(), 1, block.size(), f) != block.size() || std::fflush(f) != 0) err = errno;
  }
  std::fclose(f);
  return err;
}

TEST(FullDisk, AFullFileSystemStopsTheRunClearlyAndTheLastCheckpointResumes) {
  if (::geteuid() != 0) GTEST_SKIP() << "mounting the small tmpfs this test fills needs root";
  const std::string root = fresh_temp_dir("stal3d_full_disk");
  const std::string reference = root + "/reference";
  ASSERT_EQ(wait_for(start_train(reference, false), 600), 0) << read_file_bytes(reference + ".log");
  const auto ref_w = weights(reference + "/ckpt/adapt_final.pt");

  TmpfsMount disk(root + "/disk", 256);
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a tmpfs here";
  const std::string out = root + "/disk/run", log = root + "/run.log";  // the log stays off the full disk
  // Run until Stage I's last checkpoint exists, then stop the run there.
  const pid_t pid = start_train(out, false, log);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  while (!fs::exists(out + "/ckpt/pretrain_final.pt") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ::kill(pid, SIGKILL);
  wait_for(pid, 60);
  ASSERT_TRUE(fs::exists(out + "/ckpt/pretrain_final.pt")) << read_file_bytes(log);
  ASSERT_FALSE(fs::exists(out + "/report.json")) << "stopped before the end";

  // The disk fills up but for 2 MB: the small files of a resumed run still fit, a checkpoint
  // (9 MB with its Adam moments) fails part-way through its write.
  const std::string filler = root + "/disk/filler";
  ASSERT_EQ(fill(filler), ENOSPC);
  fs::resize_file(filler, fs::file_size(filler) - (2u << 20));
  const std::string before = read_file_bytes(log);
  const int rc = wait_for(start_train(out, true, log), 600);
  const std::string failed = read_file_bytes(log).substr(before.size());
  EXPECT_EQ(rc, 1) << "an error exit, not a crash:\n" << failed;
  EXPECT_NE(failed.find("No space left on device"), std::string::npos) << failed;
  EXPECT_NE(failed.find(out + "/"), std::string::npos) << "the error names the file:\n" << failed;
  for (const auto& e : fs::recursive_directory_iterator(out))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << "left behind: " << e.path();
  EXPECT_NO_THROW(weights(out + "/ckpt/pretrain_final.pt")) << "the last good checkpoint still loads";

  // Space again: the run resumes and ends where an uninterrupted one ends.
  fs::remove(filler);
  ASSERT_EQ(wait_for(start_train(out, true, log), 600), 0) << read_file_bytes(log);
  const auto w = weights(out + "/ckpt/adapt_final.pt");
  ASSERT_EQ(w.size(), ref_w.size());
  for (size_t i = 0; i < w.size(); ++i) EXPECT_TRUE(at::equal(w[i], ref_w[i])) << "tensor " << i;
  const size_t error_at = failed.rfind("stal3d: error");
  std::cout << "full disk: the resumed run stopped with: "
            << (error_at == std::string::npos ? failed : failed.substr(error_at)) << "\n";
  fs::remove_all(reference);
}

}  // namespace
}  // namespace stal3d::test
