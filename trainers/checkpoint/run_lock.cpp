#include "stal3d/trainers/checkpoint/run_lock.h"

#include <c10/util/Exception.h>
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <string>

namespace stal3d::trainers {

RunLock::RunLock(const std::string& run_dir) {
  std::filesystem::create_directories(run_dir);
  const std::string path = file_of(run_dir);
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  TORCH_CHECK(fd_ >= 0, "cannot open the run lock ", path, ": ", std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    std::array<char, 256> holder{};
    const ssize_t n = ::pread(fd_, holder.data(), holder.size() - 1, 0);
    ::close(fd_);
    fd_ = -1;
    std::string who = n > 0 ? std::string(holder.data(), static_cast<size_t>(n)) : "unknown";
    while (!who.empty() && (who.back() == '\n' || who.back() == ' ')) who.pop_back();
    TORCH_CHECK(err != EWOULDBLOCK, run_dir, " is in use by another stal3d train (", who,
                "); wait for it to end or choose another --output (nothing was changed)");
    TORCH_CHECK(false, "cannot lock ", path, ": ", std::strerror(err));
  }
  std::array<char, 256> host{};
  if (::gethostname(host.data(), host.size() - 1) != 0) host[0] = '\0';
  const long long since =
      std::chrono::duration_cast<std::chrono::seconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  const std::string text = "pid " + std::to_string(::getpid()) + " on " + host.data() + " since unix time " +
                           std::to_string(since) + "\n";
  // The text is for the message above only; the lock itself is the flock.
  if (::ftruncate(fd_, 0) == 0) {
    const ssize_t written = ::pwrite(fd_, text.data(), text.size(), 0);
    (void)written;
  }
}

RunLock::~RunLock() {
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace stal3d::trainers
