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

// Called with data_mutex_ held through `lock`.
bool AuthStoreServer::wait_for_keys(std::unique_lock<std::mutex>& lock, const std::vector<std::string>& keys,
                                    int64_t timeout_ms) {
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
}

// c10d's compareSet: a missing key is created only when `expected` is empty; the value now stored
// (or, for a missing key and a non-empty `expected`, `expected` itself) is returned.
std::string AuthStoreServer::compare_set(const std::string& k, const std::string& expected,
                                         const std::string& desired) {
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
  return now;
}

std::string AuthStoreServer::handle(const std::string& request) {
  if (request.empty()) throw IoError("an empty request");
  Reader in{request, 1};
  std::unique_lock<std::mutex> lock(data_mutex_);
  auto wait_keys = [&](const std::vector<std::string>& keys, int64_t timeout_ms) {
    return wait_for_keys(lock, keys, timeout_ms);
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
      return std::string(1, kOk) + field(compare_set(k, expected, desired));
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

}  // namespace stal3d::trainers::dist
