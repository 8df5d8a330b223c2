#pragma once
// The rendezvous store of multi-machine runs: a key-value store (a c10d::Store, what Gloo's
// rendezvous and the ranks' exchanges use) that rank 0 serves on the address the user named, and
// that admits only processes proving the job's secret (c10d's TCPStore listens on every interface
// and trusts whoever connects).
//
// Per connection the server sends a fresh nonce Ns; the client answers with its nonce Nc and
// HMAC(secret, "client" Ns Nc). A wrong proof gets a refusal with the reason, then the connection
// closes; a right one gets HMAC(secret, "server" Nc Ns), which the client checks in turn, so a rank
// never talks to a store that is not its job's. After that every message in either direction is
// [u32 length][u64 counter][body][HMAC(session key, direction counter body)], the session key being
// HMAC(secret, "session" Ns Nc): a changed, dropped, replayed or injected message ends the
// connection. The traffic is authenticated, not encrypted.

#include <torch/csrc/distributed/c10d/Store.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace stal3d::trainers::dist {

class AuthStoreServer {
 public:
  // Listens on `bind_addr` (an address or host name; empty = every interface) and `port` (0 = any
  // free one). Throws naming the address and port when it cannot.
  AuthStoreServer(const std::string& bind_addr, int port, std::string secret);
  ~AuthStoreServer();
  AuthStoreServer(const AuthStoreServer&) = delete;
  AuthStoreServer& operator=(const AuthStoreServer&) = delete;

  int port() const { return port_; }
  // Connections refused so far (no or wrong secret, a broken handshake or message).
  int64_t refused() const { return refused_.load(); }

 private:
  void accept_loop();
  void serve(int fd, std::string peer);
  std::string handle(const std::string& request);
  bool wait_for_keys(std::unique_lock<std::mutex>& lock, const std::vector<std::string>& keys, int64_t timeout_ms);
  std::string compare_set(const std::string& key, const std::string& expected, const std::string& desired);

  std::string secret_;
  int listen_fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> refused_{0};
  std::thread acceptor_;
  std::mutex conn_mutex_;
  std::vector<std::thread> connections_;
  std::vector<int> connection_fds_;

  std::mutex data_mutex_;
  std::condition_variable changed_;
  std::map<std::string, std::string> data_;
};

class AuthStore : public c10d::Store {
 public:
  // Connects to the server at host:port within `timeout` (retrying while it is not up yet) and
  // proves the secret; throws with the server's reason when it refuses, or naming the address when
  // the server cannot prove it holds the secret.
  AuthStore(const std::string& host, int port, std::string secret, std::chrono::milliseconds timeout);
  ~AuthStore() override;

  void set(const std::string& key, const std::vector<uint8_t>& value) override;
  std::vector<uint8_t> compareSet(const std::string& key, const std::vector<uint8_t>& expected,
                                  const std::vector<uint8_t>& desired) override;
  std::vector<uint8_t> get(const std::string& key) override;
  int64_t add(const std::string& key, int64_t value) override;
  bool deleteKey(const std::string& key) override;
  bool check(const std::vector<std::string>& keys) override;
  int64_t getNumKeys() override;
  void wait(const std::vector<std::string>& keys) override;
  void wait(const std::vector<std::string>& keys, const std::chrono::milliseconds& timeout) override;

 private:
  std::string call(const std::string& request, const std::chrono::milliseconds& wait_for);

  std::string where_;
  int fd_ = -1;
  std::string session_key_;
  uint64_t sent_ = 0, received_ = 0;
  std::mutex mutex_;
};

}  // namespace stal3d::trainers::dist
