#pragma once
// `stal3d train --nproc N`: runs N ranks of one job on this machine, torchrun-style. Each rank is a
// fresh exec of the same program (never a bare fork of a process whose OpenMP pool is running) with
// RANK / WORLD_SIZE in its environment, its share of the cores as --threads, a file store in a
// private folder (mode 0700, STAL3D_DIST_STORE_FILE) for the rendezvous and a fresh secret
// (STAL3D_DIST_TOKEN) that seals the ranks' exchanges; the collectives run on loopback, so the job
// opens no port reachable from another machine. When a rank fails, the others get `grace_s` to stop
// on their own (Gloo reports the lost peer) before they are terminated.

#include <string>
#include <vector>

namespace stal3d::trainers::dist {

struct LaunchOptions {
  int nproc = 2;
  int threads_per_rank = 1;
  double grace_s = 60.0;
  std::string temp_dir = "/tmp";  // where the private rendezvous folder is made (the CLI passes $TMPDIR)
};

// `argv` is the command line of this process (argv[0] included); "--nproc N" and any global
// "--threads N" are replaced. Returns 0 when every rank succeeded, else the first failure's exit code.
int launch_local_ranks(const std::vector<std::string>& argv, const LaunchOptions& options);

// This process's command line from /proc/self/cmdline.
std::vector<std::string> own_command_line();

// A TCP port on 127.0.0.1 that was free a moment ago (multi-machine tests on one host).
int free_local_port();

}  // namespace stal3d::trainers::dist
