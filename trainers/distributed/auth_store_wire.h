#pragma once
// The rendezvous store's wire protocol, shared by its server and its client (auth_store.h):
// frames of [u32 length][u64 counter][body][HMAC-SHA256 over direction + counter + body], bodies
// of length-prefixed fields, and the handshake's proofs of the job secret. Internal to the store.

#include <sys/socket.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace stal3d::trainers::dist::wire {

using Clock = std::chrono::steady_clock;

constexpr size_t kNonce = 32;
constexpr size_t kMac = 32;
constexpr uint32_t kMaxBody = 1u << 30;  // a frame claiming more is refused before any allocation
constexpr auto kHandshakeTimeout = std::chrono::seconds(10);

enum Op : uint8_t { kSet = 1, kGet, kAdd, kCompareSet, kDelete, kCheck, kNumKeys, kWait };
enum Status : uint8_t { kOk = 0, kTimeout = 1, kMissing = 2 };

// A broken connection or message: the connection is dropped (and, on the server, counted refused).
struct IoError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Reads exactly n bytes before `deadline` (time_point::max() = no limit).
std::string read_exact(int fd, size_t n, Clock::time_point deadline);
void write_all(int fd, const std::string& s);

// Big-endian integers on the wire.
std::string u32(uint32_t v);
uint32_t get_u32(const std::string& s, size_t at);
std::string u64(uint64_t v);
uint64_t get_u64(const std::string& s, size_t at);

void send_frame(int fd, const std::string& key, char direction, uint64_t counter, const std::string& body);
// Refuses an oversized, out-of-sequence or unauthenticated frame.
std::string recv_frame(int fd, const std::string& key, char direction, uint64_t counter, Clock::time_point deadline);

// A body field: a length-prefixed byte string; Reader takes them back in order.
std::string field(const std::string& s);
struct Reader {
  const std::string& s;
  size_t at;
  std::string next();
};

// HMAC of the secret over who + the two nonces: one side proves it holds the secret.
std::string proof(const std::string& secret, const char* who, const std::string& a, const std::string& b);

std::string to_string(const std::vector<uint8_t>& v);
std::vector<uint8_t> to_vector(const std::string& s);
std::string peer_name(const sockaddr_storage& a);

}  // namespace stal3d::trainers::dist::wire
