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
  // Measured: RMSE 0.292 -> 0.182 (plain), 0.300 -> 0.149 (mit), mean correlation over the 20
  // channels 0.22 -> 0.68, 0.25 -> 0.73; the true rig 0.148 / 0.69 on both (before the tighter
  // weights prior and the scale step the refined read 0.208 / 0.63, 0.179 / 0.61). The issue's
  // goals (0.08, 0.85) are not reached on this take, nor by the true rig: the refined model is at
  // the true rig's level; honest bounds with a margin.
  EXPECT_LT(fig.model[1].score.rmse, 0.7 * fig.model[0].score.rmse);
  EXPECT_LT(fig.model[1].score.rmse, 0.21);
  EXPECT_GT(fig.model[1].score.correlation, 0.62);
  EXPECT_GT(fig.model[1].score.correlation, fig.model[2].score.correlation - 0.06);
}

TEST(ExampleRiggingRealHead, FacecapPlainRangeOfMotion) { CheckRom("facecap_plain.glb", 5); }
TEST(ExampleRiggingRealHead, FacecapGenericMitRangeOfMotion) {
  CheckRom("facecap_head_generic_mit.glb", 15);
}

}  // namespace
}  // namespace facecast::capture::face::rigging_test
