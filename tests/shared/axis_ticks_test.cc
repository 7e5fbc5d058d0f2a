// NiceTicks (facecast/shared/axis_ticks.h), the 1-2-5 axis ticks of every chart: known ranges, and
// many random ones against the rules (nice step, covering, about five ticks).
#include "facecast/shared/axis_ticks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace facecast {
namespace {

// A step is 1, 2 or 5 times a power of ten.
bool IsNiceStep(double step) {
  const double mantissa = step / std::pow(10.0, std::floor(std::log10(step)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (std::abs(mantissa - m) < 1e-9) return true;
  }
  return false;
}

TEST(NiceTicks, KnownRanges) {
  const std::vector<double> unit = NiceTicks(0, 0.87);
  ASSERT_EQ(unit.size(), 6u);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(unit[i], 0.2 * i, 1e-12);
  const std::vector<double> big = NiceTicks(-3, 1234);
  // 1237 / 5 = 247 a tick: rounded up to the next of 1, 2, 5 x 100.
  EXPECT_DOUBLE_EQ(big.front(), -500);
  EXPECT_DOUBLE_EQ(big.back(), 1500);
  EXPECT_DOUBLE_EQ(big[1] - big[0], 500);
  // The range that printed 0.174, 0.349, ... before (0 .. 0.872 in fifths): now 0.2 steps.
  const std::vector<double> old = NiceTicks(0, 0.872);
  EXPECT_DOUBLE_EQ(old[1] - old[0], 0.2);
  EXPECT_EQ(NiceTicks(0, 10), (std::vector<double>{0, 2, 4, 6, 8, 10}));  // Bounds on ticks stay.
  const std::vector<double> symmetric = NiceTicks(-1, 1);  // Step 0.5: 0 is a tick, printed "0".
  EXPECT_EQ(symmetric, (std::vector<double>{-1, -0.5, 0, 0.5, 1}));
  EXPECT_EQ(NiceTicks(5, 5).front(), 5);  // An empty range still gets an axis: 5 .. 6.
  EXPECT_NEAR(NiceTicks(5, 5).back(), 6, 1e-12);
}

// Over many random ranges: the step is nice, the ticks cover the range, and there are about 5.
TEST(NiceTicks, CoverAnyRangeWithNiceSteps) {
  std::uint64_t state = 12345;
  auto uniform = [&] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(state >> 11) / 9007199254740992.0;
  };
  for (int i = 0; i < 2000; ++i) {
    const double scale = std::pow(10.0, 8 * uniform() - 4);
    const double lo = (uniform() - 0.5) * scale, hi = lo + uniform() * scale + 1e-12 * scale;
    const std::vector<double> t = NiceTicks(lo, hi);
    ASSERT_GE(t.size(), 2u);
    const double step = t[1] - t[0];
    EXPECT_TRUE(IsNiceStep(step)) << lo << " " << hi << " step " << step;
    EXPECT_LE(t.front(), lo + 1e-9 * scale);
    EXPECT_GE(t.back(), hi - 1e-9 * scale);
    EXPECT_LT(t.front(), lo + step);  // Not wider than one step each side.
    EXPECT_GT(t.back(), hi - step);
    EXPECT_GE(t.size(), 3u);
    EXPECT_LE(t.size(), 12u);
  }
}

}  // namespace
}  // namespace facecast
