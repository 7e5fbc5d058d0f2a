#include "facecast/shared/clock.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace facecast {
namespace {

using Steady = std::chrono::steady_clock;

std::int64_t StdUs(Steady::time_point t) {
  return std::chrono::duration_cast<std::chrono::microseconds>(t.time_since_epoch()).count();
}

std::int64_t StdNs(Steady::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

// Each reading lies between two direct steady_clock readings taken around it: same clock, same
// epoch, same unit (a system_clock or a milliseconds slip would fall outside).
TEST(ClockTest, ReadsSteadyClockInEachUnit) {
  const Steady::time_point before = Steady::now();
  const std::uint64_t us = NowUs();
  const std::int64_t ns = NowNs();
  const double s = NowSeconds();
  const Steady::time_point after = Steady::now();

  EXPECT_GE(static_cast<std::int64_t>(us), StdUs(before));
  EXPECT_LE(static_cast<std::int64_t>(us), StdUs(after));
  EXPECT_GE(ns, StdNs(before));
  EXPECT_LE(ns, StdNs(after));
  EXPECT_GE(s, static_cast<double>(StdUs(before)) / 1e6 - 1e-6);
  EXPECT_LE(s, static_cast<double>(StdUs(after) + 1) / 1e6 + 1e-6);
}

TEST(ClockTest, AdvancesAtLeastBySleptTime) {
  const std::uint64_t us0 = NowUs();
  const std::int64_t ns0 = NowNs();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const std::uint64_t us1 = NowUs();
  const std::int64_t ns1 = NowNs();
  EXPECT_GE(us1 - us0, 20'000u);
  EXPECT_GE(ns1 - ns0, 20'000'000);
}

TEST(ClockTest, NeverGoesBack) {
  std::uint64_t last = NowUs();
  for (int i = 0; i < 100'000; ++i) {
    const std::uint64_t now = NowUs();
    ASSERT_GE(now, last);
    last = now;
  }
}

}  // namespace
}  // namespace facecast
