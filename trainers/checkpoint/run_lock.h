#pragma once
// One `stal3d train` per run folder: an advisory lock (flock) on `<run>/.stal3d_train.lock`, held
// while the run lives. The kernel drops it when the process ends, however it ends, so a crashed run
// never leaves the folder stuck; a second process is refused with the holder's pid and host.

#include <string>

namespace stal3d::trainers {

class RunLock {
 public:
  // Takes the lock of `run_dir` (created if needed) or throws naming the holder.
  explicit RunLock(const std::string& run_dir);
  ~RunLock();
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;

  static std::string file_of(const std::string& run_dir) { return run_dir + "/.stal3d_train.lock"; }

 private:
  int fd_ = -1;
};

}  // namespace stal3d::trainers
