// On-the-fly correctives on the real facecap heads over the range-of-motion take (`alex_rom_3.csv`,
// 1344 frames at 10 fps, every lower channel moves), personalised and rigged, and the true rig,
// each with correctives off and on (correctives_measure.h). Minutes of CPU per head: slow.
#include <gtest/gtest.h>

#include "correctives_measure.h"

namespace facecast::capture::face::correctives_test {
namespace {

void CheckRom(const char* file, std::uint64_t seed) {
  if (!rigging_test::HaveAssets(file, "alex_rom_3.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  std::vector<Variant> variants(4);
  variants[0].name = "rigged, correctives off";
  variants[1].name = "rigged, correctives on";
  variants[1].options.correctives.basis_size = 48;
  variants[2].name = "true rig, off";
  variants[2].true_rig = true;
  variants[3].name = "true rig, correctives on";
  variants[3].true_rig = true;
  variants[3].options.correctives.basis_size = 48;
  const std::vector<RealFigures> fig =
      MeasureRealHead(file, seed, "alex_rom_3.csv", 10.0, 1344, variants);
  ASSERT_EQ(fig.size(), variants.size());
  // Measured over three wearings per head (README, "On-the-fly correctives"): the rigged model
  // RMSE +0.003 to +0.006, correlation -0.007 to +0.005, the neutral after the take -0.010 to
  // +0.006 (0.06-0.115 already without them); the true rig RMSE -0.005 to -0.017, correlation
  // +0.018 to +0.066 (plain seed 5: 0.1469 / 0.688 -> 0.1296 / 0.752; mit seed 15: 0.1470 / 0.690
  // -> 0.1401 / 0.719), its neutral after the take 0.041-0.061 -> 0.025-0.040.
  EXPECT_LT(fig[1].score.rmse, fig[0].score.rmse + 0.01);
  EXPECT_GT(fig[1].score.correlation, fig[0].score.correlation - 0.03);
  EXPECT_LT(fig[1].neutral_max, fig[0].neutral_max + 0.02);
  EXPECT_LT(fig[3].score.rmse, fig[2].score.rmse - 0.002);
  EXPECT_GT(fig[3].score.correlation, fig[2].score.correlation + 0.01);
  EXPECT_LT(fig[3].neutral_max, fig[2].neutral_max + 0.005);
}

TEST(CorrectivesRealHead, FacecapPlainRangeOfMotion) { CheckRom("facecap_plain.glb", 5); }
TEST(CorrectivesRealHead, FacecapGenericMitRangeOfMotion) {
  CheckRom("facecap_head_generic_mit.glb", 15);
}

}  // namespace
}  // namespace facecast::capture::face::correctives_test
