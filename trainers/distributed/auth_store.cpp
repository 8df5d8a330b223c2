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

#include "stal3d/trainers/distributed/auth_store_wire.h"
#include "stal3d/trainers/distributed/hmac_sha256.h"
namespace stal3d::trainers::dist {
using namespace wire;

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
