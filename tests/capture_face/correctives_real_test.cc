// On-the-fly correctives on the real facecap heads (../shared/assets-ref; skipping without it),
// personalised and rigged from a simulated enrolment (example_rigging_measure.h), and the true rig,
// each with correctives off and on (correctives_measure.h): `facial.csv` in another wearing and
// a neutral tracked after it, and the range-of-motion take (`alex_rom_3.csv`, 1344 frames at 10
// fps, every lower channel moves). Minutes of CPU per head, and the correctives are off by
// default: slow. Other settings, heads, wearings and takes: the sweep tool
// build/bin/capture_face_correctives_sweep (correctives_sweep.cc), on the same measurement.
#include <gtest/gtest.h>

#include <vector>

#include "correctives_measure.h"

namespace facecast::capture::face::correctives_test {
namespace {

void CheckRom(const char* file, std::uint64_t seed) {
  if (!rigging_test::HaveAssets(file, "alex_rom_3.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  const std::vector<Variant> variants = OffAndOn();
  const Result<std::vector<RealFigures>> measured =
      MeasureRealHead(file, seed, "alex_rom_3.csv", 10.0, 1344, variants);
  ASSERT_TRUE(measured.ok()) << measured.message();
  const std::vector<RealFigures>& fig = *measured;
  ASSERT_EQ(fig.size(), variants.size());
  // Measured over three wearings per head (README, "On-the-fly correctives"): the rigged model
  // RMSE +0.003 to +0.006, correlation -0.007 to +0.005, the neutral after the take -0.010 to
  // +0.006 (0.06-0.115 already without them); the true rig RMSE -0.005 to -0.017, correlation
  // +0.018 to +0.066 (plain seed 5: 0.1469 / 0.688 -> 0.1296 / 0.752; mit seed 15: 0.1470 / 0.690
  // -> 0.1401 / 0.719), its neutral after the take 0.041-0.061 -> 0.025-0.040.
  EXPECT_LT(fig[1].score.rmse, fig[0].score.rmse + 0.01);
  EXPECT_GT(fig[1].score.correlation, fig[0].score.correlation - 0.03);
  EXPECT_LT(fig[1].neutral_max, fig[0].neutral_max + 0.02);
  // The true rig gained while the tracker kept the neutral's normals (RMSE -0.005 to -0.017,
  // correlation +0.018 to +0.066): the correctives learnt that linearisation error. With the
  // normals following the expression (TrackerOptions::sample_normals) there is nothing left for
  // them there (true_rig_rom_test, three wearings per head: RMSE +0.0002 to +0.0021, correlation
  // -0.001 to -0.005): no gain, and no harm.
  EXPECT_LT(fig[3].score.rmse, fig[2].score.rmse + 0.005);
  EXPECT_GT(fig[3].score.correlation, fig[2].score.correlation - 0.02);
  EXPECT_LT(fig[3].neutral_max, fig[2].neutral_max + 0.02);
}

TEST(CorrectivesRealHead, FacecapPlainRangeOfMotion) { CheckRom("facecap_plain.glb", 5); }
TEST(CorrectivesRealHead, FacecapGenericMitRangeOfMotion) {
  CheckRom("facecap_head_generic_mit.glb", 15);
}

// The real heads, personalised and rigged, `facial.csv` (300 frames) and a neutral held after it,
// correctives off and on (TrackerOptions' defaults otherwise), and the true rig both ways.
// Measured over three wearings each (seeds 5 / 15 / 25; README "Tracking", on-the-fly
// correctives): the rigged model's RMSE moves by -0.0003 to +0.0029, its correlation by -0.012 to
// +0.007, the neutral after the take by -0.003 to +0.008 (at most 0.043); the frame residual falls
// by only 0.006-0.009 mm (0.54-0.59 mm, the true rig's 0.49-0.57: it is at the sensor's noise
// already, so there is little apart from the blendshapes' span to learn); the true rig stays at
// RMSE 0.025-0.027, correlation 0.88-0.93, neutral <= 0.011. No gain, no harm: they stay off.
void CheckRealHead(const char* file, std::uint64_t seed) {
  if (!rigging_test::HaveAssets(file, "facial.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  const std::vector<Variant> variants = OffAndOn();
  const Result<std::vector<RealFigures>> measured =
      MeasureRealHead(file, seed, "facial.csv", 30.0, 300, variants);
  ASSERT_TRUE(measured.ok()) << measured.message();
  const std::vector<RealFigures>& fig = *measured;
  ASSERT_EQ(fig.size(), variants.size());
  const RealFigures &off = fig[0], &on = fig[1], &rig = fig[3];
  EXPECT_GT(on.corrective_rms_m, 0.0);  // They did learn.
  EXPECT_LT(on.score.rmse, off.score.rmse + 0.006);
  EXPECT_GT(on.score.correlation, off.score.correlation - 0.03);
  EXPECT_LT(on.neutral_max, 0.06);  // No drift: a neutral after the take still reads neutral.
  EXPECT_LT(on.residual_m, off.residual_m);
  EXPECT_GT(on.residual_m, off.residual_m - 3e-5);  // Little to learn: within 0.03 mm.
  EXPECT_LE(rig.score.rmse, 0.03);
  EXPECT_GE(rig.score.correlation, 0.85);
  EXPECT_LE(rig.neutral_max, 0.02);
}

TEST(CorrectivesRealHead, FacecapPlainFacial) { CheckRealHead("facecap_plain.glb", 5); }
TEST(CorrectivesRealHead, FacecapGenericMitFacial) {
  CheckRealHead("facecap_head_generic_mit.glb", 15);
}

}  // namespace
}  // namespace facecast::capture::face::correctives_test
