#pragma once
// The per-job secret of a distributed run (--dist-token / STAL3D_DIST_TOKEN; for --nproc the
// launcher makes a random one). It keys three things: the authenticated store's handshake
// (auth_store.h), the prefix under which the job's keys live, and the seal on every share the ranks
// exchange through the store (pseudo-labels and the like): a share carries its rank and an
// HMAC-SHA256 over (key, rank, payload), so a share that was changed, replayed under another key
// or sent by a process without the secret is detected, naming the rank, instead of merged.

#include <string>

namespace stal3d::trainers::dist {

class JobSecret {
 public:
  JobSecret() = default;
  explicit JobSecret(std::string token) : token_(std::move(token)) {}

  bool empty() const { return token_.empty(); }
  const std::string& token() const { return token_; }

  // A hex prefix derived from the secret (a process without it cannot name the job's keys).
  std::string key_prefix() const;

  // "stal3d.share 1 <rank> <hex mac>\n<payload>"
  std::string seal(const std::string& key, int rank, const std::string& payload) const;
  // The payload of a share sealed for `key` by `rank`; throws naming the rank and the key for a
  // share that is malformed, comes from another rank or fails the check.
  std::string open(const std::string& key, int rank, const std::string& sealed) const;

 private:
  std::string token_;
};

}  // namespace stal3d::trainers::dist
