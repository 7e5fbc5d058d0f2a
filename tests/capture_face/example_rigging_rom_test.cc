// Example-based rigging on the real facecap heads over the whole range-of-motion take
// (`alex_rom_3.csv`, 134 s at 10 fps, every lower channel moves): the refined model against the
// transferred-only one and the true rig (example_rigging_measure.h). About a minute of CPU per
// head: labelled slow.
#include <gtest/gtest.h>

#include "example_rigging_measure.h"

namespace facecast::capture::face::rigging_test {
namespace {

void CheckRom(const char* file, std::uint64_t seed) {
  if (!HaveAssets(file, "alex_rom_3.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  const HeadFigures fig = MeasureHead(file, seed, "alex_rom_3.csv", 10.0, 1344);
  ASSERT_TRUE(fig.ok);
  // Measured with each example's pose locked on its rest (and each rest a neutral example) and the
  // tracker's normals following the expression (TrackerOptions::sample_normals, the default):
  // RMSE 0.291 -> 0.1125 (plain), 0.294 -> 0.1063 (mit), mean correlation over the 20 channels
  // 0.23 -> 0.836, 0.25 -> 0.847; the true rig 0.0884 / 0.873, 0.0906 / 0.869. With the neutral's
  // normals the refined read 0.123 / 0.80, 0.110 / 0.83 and the true rig 0.147 / 0.69, which the
  // refined model then passed: it learnt part of the tracker's linearisation error (before the
  // rests the refined read 0.182 / 0.68, 0.149 / 0.73). The goals (0.08, 0.85) are not
  // reached on this take, nor by the true rig. Bounds with a margin; the refined model within
  // 0.06 of the true rig's correlation (measured 0.037 / 0.022 below it). Since the head frame's
  // origin is the mouth's corners (head_frame.h; it moves these renders' camera): refined 0.0955 /
  // 0.873, 0.1032 / 0.852, the true rig 0.0892 / 0.872, 0.0916 / 0.868. With the evidence test on
  // (the default since session 8), before the origin moved: 0.1174 / 0.837, 0.1095 / 0.850; both,
  // merged main: 0.1043 / 0.873, 0.1062 / 0.859.
  EXPECT_LT(fig.model[1].score.rmse, 0.5 * fig.model[0].score.rmse);
  EXPECT_LT(fig.model[1].score.rmse, 0.13);
  EXPECT_GT(fig.model[1].score.correlation, 0.79);
  EXPECT_GT(fig.model[1].score.correlation, fig.model[2].score.correlation - 0.06);
}

TEST(ExampleRiggingRealHead, FacecapPlainRangeOfMotion) { CheckRom("facecap_plain.glb", 5); }
TEST(ExampleRiggingRealHead, FacecapGenericMitRangeOfMotion) {
  CheckRom("facecap_head_generic_mit.glb", 15);
}

}  // namespace
}  // namespace facecast::capture::face::rigging_test
