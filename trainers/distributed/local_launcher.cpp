#include "stal3d/trainers/distributed/local_launcher.h"

#include <arpa/inet.h>
#include <c10/util/Exception.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <thread>

#include "stal3d/trainers/distributed/hmac_sha256.h"

namespace stal3d::trainers::dist {
namespace {

bool is_flag(const std::string& arg, const std::string& name) { return arg == name || arg.rfind(name + "=", 0) == 0; }

std::vector<std::string> rank_argv(const std::vector<std::string>& argv, int threads) {
  TORCH_CHECK(!argv.empty(), "launch_local_ranks: empty command line");
  std::vector<std::string> out{argv[0], "--threads", std::to_string(threads)};
  for (size_t i = 1; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (is_flag(a, "--nproc") || is_flag(a, "--threads")) {
      if (a.find('=') == std::string::npos) ++i;  // and its value
      continue;
    }
    out.push_back(a);
  }
  return out;
}

std::string describe(int status) {
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return "was killed by signal " + std::to_string(WTERMSIG(status));
  return "stopped";
}

int exit_code(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

}  // namespace

std::vector<std::string> own_command_line() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  TORCH_CHECK(in.good(), "cannot read /proc/self/cmdline");
  const std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<std::string> args;
  std::string cur;
  for (char c : all) {
    if (c == '\0') {
      args.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) args.push_back(cur);
  return args;
}

int free_local_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  TORCH_CHECK(fd >= 0, "free_local_port: socket() failed");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof(addr);
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0;
  ::close(fd);
  TORCH_CHECK(ok, "free_local_port: could not bind a port on 127.0.0.1");
  return ntohs(addr.sin_port);
}

std::string private_dir(const std::string& temp_dir) {
  std::string templ = temp_dir + "/stal3d-dist-XXXXXX";
  // mkdtemp makes the folder with mode 0700: no other user can open the store file in it.
  TORCH_CHECK(::mkdtemp(templ.data()) != nullptr, "launch_local_ranks: cannot create a private folder under ",
              templ.substr(0, templ.size() - 18), ": ", std::strerror(errno));
  return templ;
}

namespace {

// Rank r runs the same command line with the rendezvous in its environment.
std::vector<pid_t> fork_ranks(const std::vector<std::string>& args, int nproc, const std::string& store,
                              const std::string& token) {
  std::vector<char*> cargs;
  for (const std::string& a : args) cargs.push_back(const_cast<char*>(a.c_str()));
  cargs.push_back(nullptr);
  std::vector<pid_t> pids;
  for (int r = 0; r < nproc; ++r) {
    const pid_t pid = ::fork();
    TORCH_CHECK(pid >= 0, "launch_local_ranks: fork failed for rank ", r);
    if (pid == 0) {
      ::setenv("RANK", std::to_string(r).c_str(), 1);
      ::setenv("WORLD_SIZE", std::to_string(nproc).c_str(), 1);
      ::setenv("MASTER_ADDR", "127.0.0.1", 1);
      ::setenv("STAL3D_DIST_STORE_FILE", store.c_str(), 1);
      ::setenv("STAL3D_DIST_TOKEN", token.c_str(), 1);
      ::execv("/proc/self/exe", cargs.data());
      std::cerr << "stal3d: rank " << r << ": exec of " << args[0] << " failed" << std::endl;
      ::_exit(127);
    }
    pids.push_back(pid);
  }
  return pids;
}

// Waits for every rank; `grace_s` after the first failure the ranks still running are terminated.
// Returns the first failure's exit code (0 when all succeeded).
int wait_for_ranks(const std::vector<pid_t>& pids, double grace_s) {
  int first_failure = 0;
  std::vector<bool> done(pids.size(), false);
  size_t running = pids.size();
  auto failed_at = std::chrono::steady_clock::time_point::max();
  bool terminated = false;
  while (running > 0) {
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, WNOHANG);
    if (pid > 0) {
      for (size_t r = 0; r < pids.size(); ++r) {
        if (pids[r] != pid || done[r]) continue;
        done[r] = true;
        --running;
        if (exit_code(status) != 0) {
          std::cerr << "stal3d: rank " << r << " " << describe(status) << std::endl;
          if (first_failure == 0) {
            first_failure = exit_code(status);
            failed_at = std::chrono::steady_clock::now();
          }
        }
      }
      continue;
    }
    if (!terminated && first_failure != 0 &&
        std::chrono::steady_clock::now() - failed_at > std::chrono::duration<double>(grace_s)) {
      for (size_t r = 0; r < pids.size(); ++r) {
        if (!done[r]) {
          std::cerr << "stal3d: rank " << r << " still running " << grace_s << " s after a failure; terminating it"
                    << std::endl;
          ::kill(pids[r], SIGTERM);
        }
      }
      terminated = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return first_failure;
}

}  // namespace

int launch_local_ranks(const std::vector<std::string>& argv, const LaunchOptions& o) {
  TORCH_CHECK(o.nproc >= 1, "--nproc must be >= 1, got ", o.nproc);
  TORCH_CHECK(o.threads_per_rank >= 1, "launch_local_ranks: threads per rank must be >= 1");
  const std::vector<std::string> args = rank_argv(argv, o.threads_per_rank);
  // The rendezvous is a file store in a private folder and Gloo runs on loopback: the job opens no
  // port outside this machine. The ranks share a fresh secret that seals their exchanges.
  const std::string dir = private_dir(o.temp_dir);
  const std::string token = to_hex(sha256(random_bytes(32)));
  std::cout << "stal3d: launching " << o.nproc << " ranks (rendezvous: a private file store in " << dir
            << ", collectives on loopback), " << o.threads_per_rank << " threads each" << std::endl;
  const int first_failure = wait_for_ranks(fork_ranks(args, o.nproc, dir + "/store", token), o.grace_s);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  return first_failure;
}

}  // namespace stal3d::trainers::dist
