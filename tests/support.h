#pragma once
// Test support: a seeded fixture and a message-matching throw assertion (the pattern of
// pytorch's test/cpp/api/support.h, written for stal3d).

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace stal3d::test {

// Every test starts from the same RNG state, so a failure reproduces.
class SeededTest : public ::testing::Test {
 protected:
  void SetUp() override { at::manual_seed(0); }
};

// Path of the shared fixtures (../shared/data/real), from STAL3D_SHARED_DATA set by CMake; the
// environment variable of the same name overrides it (a clone elsewhere, or a check that the
// tests which need the fixtures skip without them).
inline std::string real_data(const std::string& relative) {
  const char* env = std::getenv("STAL3D_SHARED_DATA");
  return std::string(env != nullptr && *env != '\0' ? env : STAL3D_SHARED_DATA) + "/real/" + relative;
}

}  // namespace stal3d::test

// Skips the calling test, naming the folder, when a real fixture folder is missing (a clone without
// ../shared/data/real still passes everything else).
#define STAL3D_REQUIRE_REAL_DATA(relative)                                                          \
  do {                                                                                              \
    const std::string needed_ = ::stal3d::test::real_data(relative);                                \
    if (!std::filesystem::exists(needed_))                                                          \
      GTEST_SKIP() << "needs the real fixtures in " << needed_ << " (not in this checkout)";         \
  } while (0)

// Asserts that `statement` throws a c10::Error or std::exception whose message contains `substring`.
#define STAL3D_EXPECT_THROWS_WITH(statement, substring)                                   \
  do {                                                                                    \
    bool thrown_ = false;                                                                 \
    try {                                                                                 \
      (void)(statement);                                                                  \
    } catch (const c10::Error& e_) {                                                      \
      thrown_ = true;                                                                     \
      EXPECT_NE(std::string(e_.what_without_backtrace()).find(substring), std::string::npos) \
          << "message was: " << e_.what_without_backtrace();                              \
    } catch (const std::exception& e_) {                                                  \
      thrown_ = true;                                                                     \
      EXPECT_NE(std::string(e_.what()).find(substring), std::string::npos)                \
          << "message was: " << e_.what();                                                \
    }                                                                                     \
    EXPECT_TRUE(thrown_) << "expected an exception containing '" << (substring) << "'";   \
  } while (0)
