#pragma once
// SHA-256 (FIPS 180-4) and HMAC-SHA256 (RFC 2104), for authenticating the ranks of a distributed
// job to each other and the data they exchange (job_secret.h, auth_store.h). Written here so the
// distributed layer needs no crypto library; checked against the RFC 4231 / NIST test vectors.
// This authenticates, it does not encrypt.

#include <array>
#include <cstdint>
#include <string>

namespace stal3d::trainers::dist {

using Digest = std::array<uint8_t, 32>;

Digest sha256(const std::string& data);
Digest hmac_sha256(const std::string& key, const std::string& message);

std::string to_hex(const Digest& d);
std::string to_bytes(const Digest& d);  // the 32 raw bytes
// Constant-time comparison of two byte strings (no early exit on the first difference).
bool equal_secret(const std::string& a, const std::string& b);
// `n` bytes from the kernel's random source.
std::string random_bytes(size_t n);

}  // namespace stal3d::trainers::dist
