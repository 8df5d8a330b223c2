// Who may join a distributed job and what it may send: SHA-256 / HMAC against the
// published test vectors, the sealed shares (a changed payload, another rank's seal, another key or
// another secret is refused naming the rank), and the authenticated store: the ranks' operations,
// refusals of processes without the secret (with the reason on their side) while the holders carry
// on, a store that cannot prove the secret is refused by the client, and the server listens only on
// the address it was given.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "distributed/net_sockets.h"
#include "stal3d/trainers/distributed/auth_store.h"
#include "stal3d/trainers/distributed/hmac_sha256.h"
#include "stal3d/trainers/distributed/job_secret.h"
#include "support.h"

namespace stal3d::test {
namespace {
using namespace trainers::dist;
using std::chrono::milliseconds;

std::vector<uint8_t> bytes(const std::string& s) { return {s.begin(), s.end()}; }
std::string text(const std::vector<uint8_t>& v) { return {v.begin(), v.end()}; }

TEST(DistSecurity, Sha256AndHmacMatchThePublishedVectors) {
  // FIPS 180-4 examples.
  EXPECT_EQ(to_hex(sha256("")), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(to_hex(sha256("abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(to_hex(sha256("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  // 55, 56 and 64 bytes: the padding's edge cases (one or two final blocks).
  EXPECT_EQ(to_hex(sha256(std::string(55, 'a'))), "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318");
  EXPECT_EQ(to_hex(sha256(std::string(56, 'a'))), "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a");
  EXPECT_EQ(to_hex(sha256(std::string(64, 'a'))), "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb");
  // RFC 4231 test cases 1, 2 and 6 (a key longer than the block).
  EXPECT_EQ(to_hex(hmac_sha256(std::string(20, '\x0b'), "Hi There")),
            "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
  EXPECT_EQ(to_hex(hmac_sha256("Jefe", "what do ya want for nothing?")),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
  EXPECT_EQ(to_hex(hmac_sha256(std::string(131, '\xaa'), "Test Using Larger Than Block-Size Key - Hash Key First")),
            "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54");
  EXPECT_TRUE(equal_secret("abc", "abc"));
  EXPECT_FALSE(equal_secret("abc", "abd"));
  EXPECT_FALSE(equal_secret("abc", "ab"));
  EXPECT_EQ(random_bytes(16).size(), 16u);
  EXPECT_NE(random_bytes(16), random_bytes(16));
}

TEST(DistSecurity, SealedSharesAreCheckedNamingTheRank) {
  const JobSecret secret("s3cret");
  const std::string sealed = secret.seal("pseudo_labels_round_2", 1, "{\"boxes\": []}");
  EXPECT_EQ(secret.open("pseudo_labels_round_2", 1, sealed), "{\"boxes\": []}");
  // A changed payload.
  std::string changed = sealed;
  changed.back() = ')';
  STAL3D_EXPECT_THROWS_WITH(secret.open("pseudo_labels_round_2", 1, changed),
                            "the share of rank 1 under 'pseudo_labels_round_2' fails its check");
  // Rank 1's share presented as rank 0's, or under another exchange's key.
  STAL3D_EXPECT_THROWS_WITH(secret.open("pseudo_labels_round_2", 0, sealed), "says it is from rank 1");
  STAL3D_EXPECT_THROWS_WITH(secret.open("pseudo_labels_round_3", 1, sealed), "fails its check");
  // Sealed with another secret, or not sealed at all.
  STAL3D_EXPECT_THROWS_WITH(secret.open("k", 2, JobSecret("other").seal("k", 2, "x")), "the share of rank 2 under 'k'");
  STAL3D_EXPECT_THROWS_WITH(secret.open("k", 2, "x"), "is not a sealed share");
  // The key prefix depends on the secret only.
  EXPECT_EQ(secret.key_prefix(), JobSecret("s3cret").key_prefix());
  EXPECT_NE(secret.key_prefix(), JobSecret("s3cret!").key_prefix());
}

TEST(DistSecurity, StoreServesHoldersOfTheSecretAndRefusesOthers) {
  AuthStoreServer server("127.0.0.1", 0, "job-secret");
  AuthStore a("127.0.0.1", server.port(), "job-secret", milliseconds(5000));
  AuthStore b("127.0.0.1", server.port(), "job-secret", milliseconds(5000));
  a.set("x", bytes("hello"));
  EXPECT_EQ(text(b.get("x")), "hello");
  EXPECT_EQ(a.add("n", 2), 2);
  EXPECT_EQ(b.add("n", 3), 5);
  EXPECT_EQ(text(a.get("n")), "5");
  EXPECT_EQ(text(a.compareSet("c", {}, bytes("first"))), "first") << "a missing key with an empty expectation is set";
  EXPECT_EQ(text(b.compareSet("c", bytes("wrong"), bytes("second"))), "first") << "a failed swap returns the value";
  EXPECT_EQ(text(b.compareSet("c", bytes("first"), bytes("second"))), "second");
  EXPECT_TRUE(a.check({"x", "n"}));
  EXPECT_FALSE(a.check({"x", "missing"}));
  EXPECT_EQ(a.getNumKeys(), 3);
  EXPECT_TRUE(a.deleteKey("x"));
  EXPECT_FALSE(a.deleteKey("x"));
  // A get blocks until another client sets the key.
  std::thread later([&] {
    std::this_thread::sleep_for(milliseconds(200));
    b.set("late", bytes("now"));
  });
  EXPECT_EQ(text(a.get("late")), "now");
  later.join();
  a.setTimeout(milliseconds(300));
  STAL3D_EXPECT_THROWS_WITH(a.get("never"), "timed out after 300 ms waiting for key 'never'");
  STAL3D_EXPECT_THROWS_WITH(a.wait({"never"}, milliseconds(200)), "timed out after 200 ms");

  // Without the secret, or with a wrong one: refused, with the reason, on the stranger's side.
  STAL3D_EXPECT_THROWS_WITH(AuthStore("127.0.0.1", server.port(), "", milliseconds(5000)),
                            "does not hold the job's secret (a missing or wrong --dist-token");
  STAL3D_EXPECT_THROWS_WITH(AuthStore("127.0.0.1", server.port(), "guess", milliseconds(5000)),
                            "does not hold the job's secret");
  // A raw connection that sends junk instead of the handshake.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(server.port()));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  const std::string junk(64, 'j');
  ASSERT_EQ(::send(fd, junk.data(), junk.size(), 0), static_cast<ssize_t>(junk.size()));
  char buf[256];
  while (::recv(fd, buf, sizeof(buf), 0) > 0) {
  }  // the server answers and hangs up
  ::close(fd);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (server.refused() < 3 && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(milliseconds(20));
  EXPECT_EQ(server.refused(), 3);
  // The holders carry on.
  b.set("after", bytes("ok"));
  EXPECT_EQ(text(a.get("after")), "ok");
}

TEST(DistSecurity, ClientRefusesAStoreThatCannotProveTheSecret) {
  // A listener that plays the server's part without the secret: nonce, then a made-up proof.
  const int lfd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(lfd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  socklen_t len = sizeof(addr);
  ::getsockname(lfd, reinterpret_cast<sockaddr*>(&addr), &len);
  ASSERT_EQ(::listen(lfd, 1), 0);
  std::thread fake([lfd] {
    const int c = ::accept(lfd, nullptr, nullptr);
    const std::string nonce = random_bytes(32);
    ::send(c, nonce.data(), nonce.size(), 0);
    char hello[64];
    size_t got = 0;
    while (got < sizeof(hello)) {
      const ssize_t k = ::recv(c, hello + got, sizeof(hello) - got, 0);
      if (k <= 0) break;
      got += static_cast<size_t>(k);
    }
    const std::string accept = std::string(1, '\1') + random_bytes(32);
    ::send(c, accept.data(), accept.size(), 0);
    std::this_thread::sleep_for(milliseconds(200));
    ::close(c);
  });
  STAL3D_EXPECT_THROWS_WITH(AuthStore("127.0.0.1", ntohs(addr.sin_port), "job-secret", milliseconds(5000)),
                            "could not prove it holds the job's secret");
  fake.join();
  ::close(lfd);
}

TEST(DistSecurity, TheStoreListensOnlyWhereItWasTold) {
  AuthStoreServer server("127.0.0.1", 0, "job-secret");
  bool found = false;
  for (const TcpSocket& s : tcp_sockets({::getpid()}, /*listening_only=*/true)) {
    if (s.port != server.port()) continue;
    found = true;
    EXPECT_TRUE(s.loopback()) << "listening on " << s.address;
  }
  EXPECT_TRUE(found) << "the store's socket must be visible in /proc/net/tcp";
  STAL3D_EXPECT_THROWS_WITH(AuthStoreServer("203.0.113.7", 0, "job-secret"), "cannot listen on 203.0.113.7:0");
}

}  // namespace
}  // namespace stal3d::test
