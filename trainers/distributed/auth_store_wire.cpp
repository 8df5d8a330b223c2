#include "stal3d/trainers/distributed/auth_store_wire.h"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "stal3d/trainers/distributed/hmac_sha256.h"

namespace stal3d::trainers::dist::wire {
namespace {

// Big-endian integers of N bytes on the wire.
template <int N>
std::string big_endian(uint64_t v) {
  std::string s(N, '\0');
  for (int i = 0; i < N; ++i) s[i] = static_cast<char>(v >> (8 * (N - 1 - i)));
  return s;
}
template <int N>
uint64_t from_big_endian(const std::string& s, size_t at) {
  uint64_t v = 0;
  for (int i = 0; i < N; ++i) v = v << 8 | static_cast<uint8_t>(s[at + i]);
  return v;
}

}  // namespace

// Reads exactly n bytes before `deadline` (time_point::max() = no limit).
std::string read_exact(int fd, size_t n, Clock::time_point deadline) {
  std::string out(n, '\0');
  size_t got = 0;
  while (got < n) {
    int wait_ms = -1;
    if (deadline != Clock::time_point::max()) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) throw IoError("timed out");
      wait_ms = static_cast<int>(std::min<int64_t>(left, 1 << 30));
    }
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, wait_ms);
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) throw IoError("timed out");
    const ssize_t k = ::recv(fd, out.data() + got, n - got, 0);
    if (k == 0) throw IoError("the connection was closed");
    if (k < 0) {
      if (errno == EINTR) continue;
      throw IoError(std::string("recv: ") + std::strerror(errno));
    }
    got += static_cast<size_t>(k);
  }
  return out;
}

void write_all(int fd, const std::string& s) {
  size_t sent = 0;
  while (sent < s.size()) {
    const ssize_t k = ::send(fd, s.data() + sent, s.size() - sent, MSG_NOSIGNAL);
    if (k < 0) {
      if (errno == EINTR) continue;
      throw IoError(std::string("send: ") + std::strerror(errno));
    }
    sent += static_cast<size_t>(k);
  }
}

std::string u32(uint32_t v) { return big_endian<4>(v); }
uint32_t get_u32(const std::string& s, size_t at) { return static_cast<uint32_t>(from_big_endian<4>(s, at)); }
std::string u64(uint64_t v) { return big_endian<8>(v); }
uint64_t get_u64(const std::string& s, size_t at) { return from_big_endian<8>(s, at); }

// A frame: [u32 length][u64 counter][body][mac over direction + counter + body].
void send_frame(int fd, const std::string& key, char direction, uint64_t counter, const std::string& body) {
  const std::string c = u64(counter);
  write_all(fd, u32(static_cast<uint32_t>(body.size())) + c + body +
                    to_bytes(hmac_sha256(key, std::string(1, direction) + c + body)));
}

std::string recv_frame(int fd, const std::string& key, char direction, uint64_t counter, Clock::time_point deadline) {
  const std::string head = read_exact(fd, 12, deadline);
  const uint32_t n = get_u32(head, 0);
  if (n > kMaxBody) throw IoError("a frame of " + std::to_string(n) + " bytes");
  if (get_u64(head, 4) != counter) throw IoError("a frame out of sequence (replayed or dropped)");
  const std::string body = read_exact(fd, n, deadline);
  const std::string mac = read_exact(fd, kMac, deadline);
  if (!equal_secret(mac, to_bytes(hmac_sha256(key, std::string(1, direction) + head.substr(4) + body))))
    throw IoError("a frame that fails its check (changed in transit, or not from a holder of the secret)");
  return body;
}

// Fields of a body: length-prefixed byte strings.
std::string field(const std::string& s) { return u32(static_cast<uint32_t>(s.size())) + s; }
std::string Reader::next() {
  if (at + 4 > s.size()) throw IoError("a truncated message");
  const uint32_t n = get_u32(s, at);
  if (at + 4 + n > s.size()) throw IoError("a truncated message");
  std::string v = s.substr(at + 4, n);
  at += 4 + n;
  return v;
}

std::string proof(const std::string& secret, const char* who, const std::string& a, const std::string& b) {
  return to_bytes(hmac_sha256(secret, std::string(who) + a + b));
}

std::string to_string(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }
std::vector<uint8_t> to_vector(const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); }

std::string peer_name(const sockaddr_storage& a) {
  char host[NI_MAXHOST] = "?";
  ::getnameinfo(reinterpret_cast<const sockaddr*>(&a), sizeof(a), host, sizeof(host), nullptr, 0, NI_NUMERICHOST);
  return host;
}

}  // namespace stal3d::trainers::dist::wire
