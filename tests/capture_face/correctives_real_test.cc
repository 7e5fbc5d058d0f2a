// On-the-fly correctives on the real facecap heads (../shared/assets-ref; skipping without it),
// personalised and rigged from a simulated enrolment (example_rigging_measure.h), and the true rig,
// each with correctives off and on (correctives_measure.h): `facial.csv` in another wearing and
// a neutral tracked after it, and the range-of-motion take (`alex_rom_3.csv`, 1344 frames at 10
// fps, every lower channel moves). Minutes of CPU per head, and the correctives are off by
// default: slow.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "correctives_measure.h"

namespace facecast::capture::face::correctives_test {
namespace {

// The rigged model and the true rig, each with correctives off and on (K 48).
std::vector<Variant> OffAndOn() {
  std::vector<Variant> variants(4);
  variants[0].name = "rigged, correctives off";
  variants[1].name = "rigged, correctives on";
  variants[1].options.correctives.basis_size = 48;
  variants[2].name = "true rig, off";
  variants[2].true_rig = true;
  variants[3].name = "true rig, correctives on";
  variants[3].true_rig = true;
  variants[3].options.correctives.basis_size = 48;
  return variants;
}

void CheckRom(const char* file, std::uint64_t seed) {
  if (!rigging_test::HaveAssets(file, "alex_rom_3.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  const std::vector<Variant> variants = OffAndOn();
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
  const std::vector<RealFigures> fig =
      MeasureRealHead(file, seed, "facial.csv", 30.0, 300, variants);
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

// Development sweeps: CORR_VARIANTS="basis[:prior[:memory[:update[:neutral_only]]]];..."
// (basis 0 = off; "rig" = the true rig), CORR_HEADS, CORR_SEEDS, CORR_TAKE.
std::vector<Variant> VariantsFromEnvironment() {
  std::vector<Variant> out;
  const char* env = std::getenv("CORR_VARIANTS");
  std::string spec = env != nullptr ? env : "0;48";
  std::size_t start = 0;
  while (start <= spec.size()) {
    const std::size_t end = std::min(spec.find(';', start), spec.size());
    const std::string item = spec.substr(start, end - start);
    start = end + 1;
    if (item.empty()) continue;
    Variant v;
    v.name = item;
    std::string rest = item;
    if (item.rfind("rig", 0) == 0) {
      v.true_rig = true;
      rest = item.size() > 4 ? item.substr(4) : "0";
    }
    {
      double f[7] = {0,
                     v.options.correctives.prior_frames,
                     v.options.correctives.memory_frames,
                     static_cast<double>(v.options.correctives.update_frames),
                     0,
                     1,
                     1};
      std::sscanf(rest.c_str(), "%lf:%lf:%lf:%lf:%lf:%lf:%lf", &f[0], &f[1], &f[2], &f[3], &f[4],
                  &f[5], &f[6]);
      v.options.correctives.apply_neutral = f[6] != 0;
      v.options.correctives.apart_from_expressions = f[5] != 0;
      v.options.correctives.basis_size = static_cast<int>(f[0]);
      v.options.correctives.prior_frames = f[1];
      v.options.correctives.memory_frames = f[2];
      v.options.correctives.update_frames = static_cast<int>(f[3]);
      v.options.correctives.neutral_only = f[4] != 0;
    }
    out.push_back(v);
  }
  return out;
}

TEST(CorrectivesRealHead, Sweep) {
  if (std::getenv("CORR_VARIANTS") == nullptr) GTEST_SKIP() << "development sweep: CORR_VARIANTS";
  const char* heads = std::getenv("CORR_HEADS");
  const char* seeds = std::getenv("CORR_SEEDS");
  const char* take = std::getenv("CORR_TAKE");
  const std::string t = take != nullptr ? take : "facial.csv";
  const bool rom = t == "alex_rom_3.csv";
  std::vector<std::string> files;
  const std::string h = heads != nullptr ? heads : "facecap_plain.glb,facecap_head_generic_mit.glb";
  for (std::size_t a = 0; a <= h.size();) {
    const std::size_t b = std::min(h.find(',', a), h.size());
    if (b > a) files.push_back(h.substr(a, b - a));
    a = b + 1;
  }
  const std::string sd = seeds != nullptr ? seeds : "5";
  std::vector<int> seed_list;
  for (std::size_t a = 0; a <= sd.size();) {
    const std::size_t b = std::min(sd.find(',', a), sd.size());
    if (b > a) seed_list.push_back(std::atoi(sd.substr(a, b - a).c_str()));
    a = b + 1;
  }
  const std::vector<Variant> variants = VariantsFromEnvironment();
  for (const std::string& file : files) {
    if (!rigging_test::HaveAssets(file.c_str(), t.c_str())) GTEST_SKIP() << "no assets";
    for (int seed : seed_list)
      MeasureRealHead(file.c_str(), seed, t.c_str(), rom ? 10.0 : 30.0, rom ? 1344 : 300, variants);
  }
}

}  // namespace
}  // namespace facecast::capture::face::correctives_test
