#include "stal3d/trainers/distributed/job_secret.h"

#include <c10/util/Exception.h>

#include "stal3d/trainers/distributed/hmac_sha256.h"

namespace stal3d::trainers::dist {
namespace {

constexpr const char* kHeader = "stal3d.share 1 ";

std::string mac(const std::string& token, const std::string& key, int rank, const std::string& payload) {
  // Length-prefixed fields: no two (key, rank, payload) triples hash the same text.
  const std::string text = std::to_string(key.size()) + ":" + key + "|" + std::to_string(rank) + "|" + payload;
  return to_hex(hmac_sha256(token, text));
}

}  // namespace

std::string JobSecret::key_prefix() const { return to_hex(hmac_sha256(token_, "stal3d job keys")).substr(0, 24); }

std::string JobSecret::seal(const std::string& key, int rank, const std::string& payload) const {
  return std::string(kHeader) + std::to_string(rank) + " " + mac(token_, key, rank, payload) + "\n" + payload;
}

std::string JobSecret::open(const std::string& key, int rank, const std::string& sealed) const {
  const std::string header = kHeader;
  const size_t nl = sealed.find('\n');
  TORCH_CHECK(sealed.rfind(header, 0) == 0 && nl != std::string::npos, "distributed: the share of rank ", rank,
              " under '", key, "' is not a sealed share (", sealed.size(), " bytes); refusing to use it");
  const std::string fields = sealed.substr(header.size(), nl - header.size());
  const size_t space = fields.find(' ');
  TORCH_CHECK(space != std::string::npos, "distributed: the share of rank ", rank, " under '", key,
              "' has a malformed header; refusing to use it");
  const std::string said_rank = fields.substr(0, space), said_mac = fields.substr(space + 1);
  TORCH_CHECK(said_rank == std::to_string(rank), "distributed: the share expected from rank ", rank, " under '", key,
              "' says it is from rank ", said_rank, "; refusing to use it");
  const std::string payload = sealed.substr(nl + 1);
  TORCH_CHECK(equal_secret(said_mac, mac(token_, key, rank, payload)), "distributed: the share of rank ", rank,
              " under '", key,
              "' fails its check against the job's secret (changed in transit, or not sent by a rank of this job); "
              "stopping instead of merging it");
  return payload;
}

}  // namespace stal3d::trainers::dist
