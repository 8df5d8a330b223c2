#pragma once
// Where a data-parallel process sits in its job and how it meets the others: torchrun-style
// RANK / WORLD_SIZE / MASTER_ADDR / MASTER_PORT (or the train command's flags), the rendezvous
// store (a private file store for the ranks of one machine, an authenticated TCP store on the
// master across machines), Gloo for the collectives, and the job's secret.

#include <cstdint>
#include <string>

namespace stal3d::trainers::dist {

struct DistOptions {
  int rank = 0;
  int world_size = 1;
  std::string master_addr = "127.0.0.1";  // rank 0's host; it serves the store there, on this address
  int master_port = 29500;
  // The address or network interface this rank's Gloo transport binds to. Empty: 127.0.0.1 when the
  // master is on loopback, else the interface named by GLOO_SOCKET_IFNAME, else the address the
  // host name resolves to (often unroutable in containers: pass one).
  std::string local_addr;
  std::string interface;
  // How long a collective or the rendezvous may wait for a peer before the run stops with an error
  // (a rank-0-only evaluation while the others wait in a barrier must fit in it).
  double timeout_s = 1800;
  // Gradients are all-reduced in buckets of about this size (one collective per bucket).
  int64_t bucket_bytes = int64_t{16} << 20;
  // The job's secret (--dist-token / STAL3D_DIST_TOKEN): every rank proves it to the store, and
  // it seals what the ranks exchange. Required across machines; `stal3d train --nproc` makes one.
  std::string token;
  // Ranks of one machine (--nproc): the rendezvous is a c10d FileStore at this path (in a folder
  // only the user can open) and Gloo runs on loopback, so the job opens no network port. Empty:
  // the authenticated TCP store on master_addr:master_port.
  std::string store_file;

  bool distributed() const { return world_size > 1; }
};

// Fills rank, world size, master address / port, the interface (GLOO_SOCKET_IFNAME), the timeout
// (STAL3D_DIST_TIMEOUT, seconds), the secret (STAL3D_DIST_TOKEN) and the file store
// (STAL3D_DIST_STORE_FILE) from the environment over `defaults`; errors name the variable.
DistOptions dist_options_from_env(DistOptions defaults = {});

// Throws naming the field unless 0 <= rank < world_size, the port is in 1..65535, the timeout and
// bucket size are positive, and a multi-machine job (no store file) has a secret.
void validate(const DistOptions& options);

}  // namespace stal3d::trainers::dist
