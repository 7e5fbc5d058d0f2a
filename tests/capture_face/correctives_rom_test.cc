// On-the-fly correctives on the real facecap heads over the range-of-motion take (`alex_rom_3.csv`,
// 1344 frames at 10 fps, every lower channel moves), personalised and rigged, off and on, and the
// true rig with them on (correctives_measure.h). Minutes of CPU per head: labelled slow.
#include <gtest/gtest.h>

#include "correctives_measure.h"

namespace facecast::capture::face::correctives_test {
namespace {

void CheckRom(const char* file, std::uint64_t seed) {
  if (!rigging_test::HaveAssets(file, "alex_rom_3.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  std::vector<Variant> variants(3);
  variants[0].name = "rigged, correctives off";
  variants[1].name = "rigged, correctives on";
  variants[1].options.correctives.basis_size = 48;
  variants[2].name = "true rig, correctives on";
  variants[2].true_rig = true;
  variants[2].options.correctives.basis_size = 48;
  const std::vector<RealFigures> fig =
      MeasureRealHead(file, seed, "alex_rom_3.csv", 10.0, 1344, variants);
  ASSERT_EQ(fig.size(), variants.size());
  // Measured: see the README's table (three wearings per head); bounds as the facial.csv test's.
  EXPECT_LT(fig[1].score.rmse, fig[0].score.rmse + 0.01);
  EXPECT_GT(fig[1].score.correlation, fig[0].score.correlation - 0.03);
  EXPECT_LT(fig[1].neutral_max, 0.08);
  EXPECT_LT(fig[2].score.rmse, 0.17);
}

TEST(CorrectivesRealHead, FacecapPlainRangeOfMotion) { CheckRom("facecap_plain.glb", 5); }
TEST(CorrectivesRealHead, FacecapGenericMitRangeOfMotion) {
  CheckRom("facecap_head_generic_mit.glb", 15);
}

}  // namespace
}  // namespace facecast::capture::face::correctives_test
