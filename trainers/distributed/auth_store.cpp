#include "stal3d/trainers/distributed/auth_store.h"

#include <arpa/inet.h>
#include <c10/util/Exception.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <iostream>

#include "stal3d/trainers/distributed/hmac_sha256.h"

namespace stal3d::trainers::dist {
namespace {

using Clock = std::chrono::steady_clock;

constexpr size_t kNonce = 32;
constexpr size_t kMac = 32;
constexpr uint32_t kMaxBody = 1u << 30;  // a frame claiming more is refused before any allocation
constexpr auto kHandshakeTimeout = std::chrono::seconds(10);

enum Op : uint8_t { kSet = 1, kGet, kAdd, kCompareSet, kDelete, kCheck, kNumKeys, kWait };
enum Status : uint8_t { kOk = 0, kTimeout = 1, kMissing = 2 };

struct IoError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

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
struct Reader {
  const std::string& s;
  size_t at;
  std::string next() {
    if (at + 4 > s.size()) throw IoError("a truncated message");
    const uint32_t n = get_u32(s, at);
    if (at + 4 + n > s.size()) throw IoError("a truncated message");
    std::string v = s.substr(at + 4, n);
    at += 4 + n;
    return v;
  }
};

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

}  // namespace

// ---------------------------------------------------------------------------------------------
AuthStoreServer::AuthStoreServer(const std::string& bind_addr, int port, std::string secret)
    : secret_(std::move(secret)) {
  TORCH_CHECK(!secret_.empty(), "AuthStoreServer: the job's secret is empty");
  const std::string where = (bind_addr.empty() ? std::string("*") : bind_addr) + ":" + std::to_string(port);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* res = nullptr;
  const int rc = ::getaddrinfo(bind_addr.empty() ? nullptr : bind_addr.c_str(), std::to_string(port).c_str(), &hints,
                               &res);
  TORCH_CHECK(rc == 0, "distributed: cannot resolve the store address ", where, ": ", ::gai_strerror(rc));
  std::string last_error = "no address";
  for (addrinfo* a = res; a != nullptr && listen_fd_ < 0; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype, a->ai_protocol);
    if (fd < 0) continue;
    const int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
    if (::bind(fd, a->ai_addr, a->ai_addrlen) == 0 && ::listen(fd, 64) == 0) {
      listen_fd_ = fd;
    } else {
      last_error = std::strerror(errno);
      ::close(fd);
    }
  }
  ::freeaddrinfo(res);
  TORCH_CHECK(listen_fd_ >= 0, "distributed: the rendezvous store cannot listen on ", where,
              " (is it an address of this machine, and the port free?): ", last_error);
  sockaddr_storage bound{};
  socklen_t len = sizeof(bound);
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&bound), &len);
  port_ = ntohs(bound.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port
                                            : reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
  acceptor_ = std::thread([this] { accept_loop(); });
}

AuthStoreServer::~AuthStoreServer() {
  stop_ = true;
  if (acceptor_.joinable()) acceptor_.join();
  {
    std::lock_guard<std::mutex> lock(conn_mutex_);
    for (int fd : connection_fds_) ::shutdown(fd, SHUT_RDWR);
  }
  changed_.notify_all();
  for (std::thread& t : connections_) t.join();
  if (listen_fd_ >= 0) ::close(listen_fd_);
}

void AuthStoreServer::accept_loop() {
  while (!stop_) {
    pollfd p{listen_fd_, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    sockaddr_storage peer{};
    socklen_t len = sizeof(peer);
    const int fd = ::accept(listen_fd_, reinterpret_cast<sockaddr*>(&peer), &len);
    if (fd < 0) continue;
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
    std::lock_guard<std::mutex> lock(conn_mutex_);
    connection_fds_.push_back(fd);
    connections_.emplace_back([this, fd, name = peer_name(peer)] { serve(fd, name); });
  }
}

void AuthStoreServer::serve(int fd, std::string peer) {
  std::string stage = "handshake";
  try {
    const std::string ns = random_bytes(kNonce);
    write_all(fd, ns);
    const auto deadline = Clock::now() + kHandshakeTimeout;
    const std::string nc = read_exact(fd, kNonce, deadline);
    const std::string claim = read_exact(fd, kMac, deadline);
    if (!equal_secret(claim, proof(secret_, "client", ns, nc))) {
      const std::string reason =
          "refused by the job's rendezvous store: this process does not hold the job's secret (a missing or wrong "
          "--dist-token / STAL3D_DIST_TOKEN)";
      write_all(fd, std::string(1, '\0') + u32(static_cast<uint32_t>(reason.size())) + reason);
      throw IoError("no or a wrong secret");
    }
    write_all(fd, std::string(1, '\1') + proof(secret_, "server", nc, ns));
    const std::string key = to_bytes(hmac_sha256(secret_, "session" + ns + nc));
    stage = "session";
    for (uint64_t counter = 0; !stop_; ++counter) {
      std::string request;
      try {
        request = recv_frame(fd, key, 'c', counter, Clock::time_point::max());
      } catch (const IoError&) {
        if (stop_) break;
        // A rank that finished closes its connection; anything else was a broken message.
        throw;
      }
      send_frame(fd, key, 's', counter, handle(request));
    }
  } catch (const IoError& e) {
    const std::string what = e.what();
    if (stage == "handshake" || what.find("closed") == std::string::npos) {
      if (!stop_) {
        ++refused_;
        std::cerr << "stal3d: distributed: the rendezvous store refused a connection from " << peer << " ("
                  << stage << ": " << what << "); the job goes on" << std::endl;
      }
    }
  } catch (const std::exception& e) {
    ++refused_;
    std::cerr << "stal3d: distributed: the rendezvous store dropped a connection from " << peer << ": " << e.what()
              << std::endl;
  }
  ::shutdown(fd, SHUT_RDWR);
  std::lock_guard<std::mutex> lock(conn_mutex_);
  for (int& f : connection_fds_)
    if (f == fd) f = -1;
  ::close(fd);
}

std::string AuthStoreServer::handle(const std::string& request) {
  if (request.empty()) throw IoError("an empty request");
  Reader in{request, 1};
  std::unique_lock<std::mutex> lock(data_mutex_);
  auto wait_keys = [&](const std::vector<std::string>& keys, int64_t timeout_ms) {
    auto all = [&] {
      for (const auto& k : keys)
        if (!data_.count(k)) return false;
      return true;
    };
    if (timeout_ms <= 0) {
      changed_.wait(lock, [&] { return stop_ || all(); });
    } else if (!changed_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return stop_ || all(); })) {
      return false;
    }
    return all();
  };
  switch (static_cast<Op>(request[0])) {
    case kSet: {
      const std::string k = in.next();
      data_[k] = in.next();
      changed_.notify_all();
      return std::string(1, kOk);
    }
    case kGet: {
      const std::string k = in.next();
      const int64_t timeout_ms = std::stoll(in.next());
      if (!wait_keys({k}, timeout_ms)) return std::string(1, kTimeout);
      return std::string(1, kOk) + field(data_[k]);
    }
    case kAdd: {
      const std::string k = in.next();
      const int64_t delta = std::stoll(in.next());
      const auto found = data_.find(k);
      const int64_t v = (found == data_.end() ? 0 : std::stoll(found->second)) + delta;
      data_[k] = std::to_string(v);
      changed_.notify_all();
      return std::string(1, kOk) + field(std::to_string(v));
    }
    case kCompareSet: {
      const std::string k = in.next(), expected = in.next(), desired = in.next();
      const auto found = data_.find(k);
      std::string now;
      if (found == data_.end()) {
        now = expected.empty() ? desired : expected;
        if (expected.empty()) data_[k] = desired;
      } else if (found->second == expected) {
        found->second = now = desired;
      } else {
        now = found->second;
      }
      changed_.notify_all();
      return std::string(1, kOk) + field(now);
    }
    case kDelete: {
      const bool erased = data_.erase(in.next()) > 0;
      return std::string(1, erased ? kOk : kMissing);
    }
    case kCheck: {
      const int64_t n = std::stoll(in.next());
      bool all = true;
      for (int64_t i = 0; i < n; ++i) all = data_.count(in.next()) > 0 && all;
      return std::string(1, all ? kOk : kMissing);
    }
    case kNumKeys:
      return std::string(1, kOk) + field(std::to_string(data_.size()));
    case kWait: {
      const int64_t timeout_ms = std::stoll(in.next());
      const int64_t n = std::stoll(in.next());
      std::vector<std::string> keys;
      for (int64_t i = 0; i < n; ++i) keys.push_back(in.next());
      return std::string(1, wait_keys(keys, timeout_ms) ? kOk : kTimeout);
    }
  }
  throw IoError("an unknown request");
}

// ---------------------------------------------------------------------------------------------
AuthStore::AuthStore(const std::string& host, int port, std::string secret, std::chrono::milliseconds timeout)
    : c10d::Store(timeout), where_(host + ":" + std::to_string(port)) {
  const auto deadline = Clock::now() + timeout;
  std::string last_error;
  // The server may not be up yet: retry the connection until the timeout.
  while (fd_ < 0) {
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* res = nullptr;
    const int rc = ::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &res);
    TORCH_CHECK(rc == 0, "distributed: cannot resolve the rendezvous store ", where_, ": ", ::gai_strerror(rc));
    for (addrinfo* a = res; a != nullptr && fd_ < 0; a = a->ai_next) {
      const int fd = ::socket(a->ai_family, a->ai_socktype, a->ai_protocol);
      if (fd < 0) continue;
      if (::connect(fd, a->ai_addr, a->ai_addrlen) == 0) {
        fd_ = fd;
      } else {
        last_error = std::strerror(errno);
        ::close(fd);
      }
    }
    ::freeaddrinfo(res);
    if (fd_ >= 0) break;
    TORCH_CHECK(Clock::now() < deadline, "distributed: could not reach the rendezvous store at ", where_, " within ",
                std::chrono::duration_cast<std::chrono::seconds>(timeout).count(), " s: ", last_error);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
  try {
    const auto hs = Clock::now() + kHandshakeTimeout;
    const std::string ns = read_exact(fd_, kNonce, hs);
    const std::string nc = random_bytes(kNonce);
    write_all(fd_, nc + proof(secret, "client", ns, nc));
    const std::string verdict = read_exact(fd_, 1, hs);
    if (verdict[0] == '\0') {
      const uint32_t n = get_u32(read_exact(fd_, 4, hs), 0);
      TORCH_CHECK(n < 4096, "distributed: the store at ", where_, " refused this process");
      TORCH_CHECK(false, "distributed: ", read_exact(fd_, n, hs), " (store ", where_, ")");
    }
    TORCH_CHECK(equal_secret(read_exact(fd_, kMac, hs), proof(secret, "server", nc, ns)), "distributed: the store at ",
                where_, " could not prove it holds the job's secret: it is not this job's rendezvous (another job on "
                "that port, or a different --dist-token); refusing to use it");
    session_key_ = to_bytes(hmac_sha256(secret, "session" + ns + nc));
  } catch (const IoError& e) {
    ::close(fd_);
    fd_ = -1;
    TORCH_CHECK(false, "distributed: the handshake with the rendezvous store at ", where_, " failed: ", e.what());
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
}

AuthStore::~AuthStore() {
  if (fd_ >= 0) ::close(fd_);
}

std::string AuthStore::call(const std::string& request, const std::chrono::milliseconds& wait_for) {
  std::lock_guard<std::mutex> lock(mutex_);
  TORCH_CHECK(fd_ >= 0, "distributed: the connection to the rendezvous store at ", where_, " is closed");
  try {
    send_frame(fd_, session_key_, 'c', sent_++, request);
    // The server answers a blocking request when its own timeout ends; allow for the network.
    const auto deadline = wait_for.count() > 0 ? Clock::now() + wait_for + std::chrono::seconds(30)
                                               : Clock::time_point::max();
    return recv_frame(fd_, session_key_, 's', received_++, deadline);
  } catch (const IoError& e) {
    ::close(fd_);
    fd_ = -1;
    TORCH_CHECK(false, "distributed: the rendezvous store at ", where_, " failed: ", e.what());
  }
  return {};
}

void AuthStore::set(const std::string& key, const std::vector<uint8_t>& value) {
  call(std::string(1, kSet) + field(key) + field(to_string(value)), {});
}

std::vector<uint8_t> AuthStore::compareSet(const std::string& key, const std::vector<uint8_t>& expected,
                                           const std::vector<uint8_t>& desired) {
  const std::string r =
      call(std::string(1, kCompareSet) + field(key) + field(to_string(expected)) + field(to_string(desired)), {});
  return to_vector(Reader{r, 1}.next());
}

std::vector<uint8_t> AuthStore::get(const std::string& key) {
  const std::string r = call(std::string(1, kGet) + field(key) + field(std::to_string(timeout_.count())), timeout_);
  TORCH_CHECK(r[0] == kOk, "distributed: timed out after ", timeout_.count(), " ms waiting for key '", key,
              "' in the rendezvous store at ", where_);
  return to_vector(Reader{r, 1}.next());
}

int64_t AuthStore::add(const std::string& key, int64_t value) {
  const std::string r = call(std::string(1, kAdd) + field(key) + field(std::to_string(value)), {});
  return std::stoll(Reader{r, 1}.next());
}

bool AuthStore::deleteKey(const std::string& key) { return call(std::string(1, kDelete) + field(key), {})[0] == kOk; }

bool AuthStore::check(const std::vector<std::string>& keys) {
  std::string req = std::string(1, kCheck) + field(std::to_string(keys.size()));
  for (const auto& k : keys) req += field(k);
  return call(req, {})[0] == kOk;
}

int64_t AuthStore::getNumKeys() { return std::stoll(Reader{call(std::string(1, kNumKeys), {}), 1}.next()); }

void AuthStore::wait(const std::vector<std::string>& keys) { wait(keys, timeout_); }

void AuthStore::wait(const std::vector<std::string>& keys, const std::chrono::milliseconds& timeout) {
  std::string req = std::string(1, kWait) + field(std::to_string(timeout.count())) + field(std::to_string(keys.size()));
  for (const auto& k : keys) req += field(k);
  TORCH_CHECK(call(req, timeout)[0] == kOk, "distributed: timed out after ", timeout.count(),
              " ms waiting for ", keys.size(), " key(s) in the rendezvous store at ", where_);
}

}  // namespace stal3d::trainers::dist
