// The true rig over large motions (issue 9; FACECAST_ASSETS_REF, skipping without it): each facecap
// head rendered through the headset performing the Live Link range-of-motion take
// (`alex_rom_3.csv`, 1344 frames at 10 fps, every lower channel moves, the jaw opens centimetres)
// and tracked with itself, depth alone, with the samples' normals held at the neutral's, following
// the expression linearly (the default) and recomputed exactly from the posed mesh (the
// reference). Each head about 40 s (two trackers over 1344 frames): slow. The README's tables come
// from the sweep tool on the same measurement (normals_sweep.cc).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/capture/face/face_generator.h"
#include "facecast/shared/arkit_curves.h"
#include "linearisation_measure.h"

namespace facecast::capture::face::linearisation_test {
namespace {

// The whole take, the default (linear normals) against the neutral's normals. Measured over three
// wearings per head (README "Measured"): plain 0.1411 / 0.710 -> 0.0889 / 0.869, mit 0.1438 /
// 0.703 -> 0.0925 / 0.865 (RMSE / mean correlation over the 20 channels).
void CheckWholeTake(const char* file, std::uint64_t seed) {
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  if (!rig.ok() || !std::filesystem::exists(AssetsRef() / "curves/livelinkface/alex_rom_3.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF: " << file << " or alex_rom_3.csv missing";
  const std::vector<Weights> w = LiveLinkTake("alex_rom_3.csv", 10.0, 1344);
  ASSERT_FALSE(w.empty());
  std::vector<Variant> variants(2);
  variants[0].name = "default";
  variants[1].name = "neutral";
  variants[1].options.sample_normals = "neutral";
  const std::vector<VariantFigures> fig = TrackVariants(*rig, w, seed, variants, true);
  ASSERT_EQ(fig.size(), 2u);
  for (std::size_t i = 0; i < fig.size(); ++i)
    PrintVariant(file, seed, "alex_rom_3.csv", variants[i], fig[i]);
  EXPECT_LT(fig[0].score.rmse, 0.10);
  EXPECT_GT(fig[0].score.correlation, 0.85);
  EXPECT_LT(fig[0].score.rmse, fig[1].score.rmse - 0.03);
  EXPECT_GT(fig[0].score.correlation, fig[1].score.correlation + 0.08);
  // How far the normals turn: what the neutral's normals get wrong, and the linear model's rest.
  EXPECT_GT(fig[0].turn.over_10deg, 0.10);
  EXPECT_LT(fig[0].turn.linear_p90, 0.5 * fig[0].turn.neutral_p90);
}

TEST(TrueRigRom, FacecapPlainWholeTake) { CheckWholeTake("facecap_plain.glb", 6); }
TEST(TrueRigRom, FacecapGenericMitWholeTake) { CheckWholeTake("facecap_head_generic_mit.glb", 16); }

}  // namespace
}  // namespace facecast::capture::face::linearisation_test
