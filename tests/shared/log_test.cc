// RateLimitedLog (shared/log.h), which keeps remote-caused lines (dropped datagrams, replaced
// connections) from flooding the log: a burst per period, then a count of what it held back,
// reported with the next line let through.
#include "facecast/shared/log.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace facecast {
namespace {

TEST(RateLimitedLog, LetsABurstThroughPerPeriodAndReportsWhatItSuppressed) {
  constexpr auto kPeriod = std::chrono::milliseconds(300);
  RateLimitedLog log(3, kPeriod);
  const auto start = std::chrono::steady_clock::now();
  int allowed = 0;
  std::uint64_t suppressed = 99;
  for (int i = 0; i < 10; ++i) {
    if (log.Allow(&suppressed)) {
      ++allowed;
      EXPECT_EQ(suppressed, 0u) << "line " << i;
    }
  }
  if (std::chrono::steady_clock::now() - start >= kPeriod)
    GTEST_SKIP() << "ten calls took longer than the period on this machine";
  EXPECT_EQ(allowed, 3);
  std::this_thread::sleep_for(kPeriod + std::chrono::milliseconds(50));
  ASSERT_TRUE(log.Allow(&suppressed));
  EXPECT_EQ(suppressed, 7u);  // Held back in the first period, said once.
  ASSERT_TRUE(log.Allow(&suppressed));
  EXPECT_EQ(suppressed, 0u);
}

}  // namespace
}  // namespace facecast
