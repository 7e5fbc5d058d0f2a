// The true rig over large motions (issue 9; FACECAST_ASSETS_REF, skipping without it): each facecap
// head rendered through the headset performing the Live Link range-of-motion take
// (`alex_rom_3.csv`, 1344 frames at 10 fps, every lower channel moves, the jaw opens centimetres)
// and tracked with itself, depth alone, with the samples' normals held at the neutral's, following
// the expression linearly (the default) and recomputed exactly from the posed mesh (the
// reference). Each head about 40 s (two trackers over 1344 frames), the sweep minutes: slow.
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

std::vector<Weights> Take(const char* take, double fps, int frames) {
  Result<ArkitCurves> curves = LoadArkitCurves(AssetsRef() / "curves/livelinkface" / take);
  EXPECT_TRUE(curves.ok()) << curves.message();
  if (!curves.ok()) return {};
  std::vector<Weights> w(frames);
  for (int f = 0; f < frames; ++f) curves->Sample(f / fps, &w[f]);
  return w;
}

void Print(const char* file, std::uint64_t seed, const char* take, const Variant& v,
           const VariantFigures& fig) {
  std::printf(
      "%s seed %llu %s [%s]: RMSE %.4f, correlation %.3f over %d, residual %.3f mm, pose error "
      "%.2f mm %.2f deg; normals "
      "turned p50/p90/p99/max %.1f/%.1f/%.1f/%.1f deg (%.1f %% over 10), linear model off by "
      "%.2f/%.2f/%.2f/%.1f deg\n",
      file, static_cast<unsigned long long>(seed), take, v.name.c_str(), fig.score.rmse,
      fig.score.correlation, fig.score.moving, 1000.0 * fig.residual_m, fig.pose_mm, fig.pose_deg,
      fig.turn.neutral_p50, fig.turn.neutral_p90, fig.turn.neutral_p99, fig.turn.neutral_max,
      100.0 * fig.turn.over_10deg, fig.turn.linear_p50, fig.turn.linear_p90, fig.turn.linear_p99,
      fig.turn.linear_max);
}

// The whole take, the default (linear normals) against the neutral's normals. Measured over three
// wearings per head (README "Measured"): plain 0.1411 / 0.710 -> 0.0889 / 0.869, mit 0.1438 /
// 0.703 -> 0.0925 / 0.865 (RMSE / mean correlation over the 20 channels).
void CheckWholeTake(const char* file, std::uint64_t seed) {
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  if (!rig.ok() || !std::filesystem::exists(AssetsRef() / "curves/livelinkface/alex_rom_3.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF: " << file << " or alex_rom_3.csv missing";
  const std::vector<Weights> w = Take("alex_rom_3.csv", 10.0, 1344);
  ASSERT_FALSE(w.empty());
  std::vector<Variant> variants(2);
  variants[0].name = "default";
  variants[1].name = "neutral";
  variants[1].options.sample_normals = "neutral";
  const std::vector<VariantFigures> fig = TrackVariants(*rig, w, seed, variants, true);
  ASSERT_EQ(fig.size(), 2u);
  for (std::size_t i = 0; i < fig.size(); ++i)
    Print(file, seed, "alex_rom_3.csv", variants[i], fig[i]);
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

// Development sweep: ROM_VARIANTS="neutral;linear;exact;neutral+corr", ROM_HEADS, ROM_SEEDS,
// ROM_TAKE (facial.csv: 300 frames at 30 fps; neutral: 60 neutral frames), ROM_FRAMES.
TEST(TrueRigRom, Sweep) {
  const char* env = std::getenv("ROM_VARIANTS");
  if (env == nullptr) GTEST_SKIP() << "development sweep: ROM_VARIANTS";
  auto split = [](const std::string& s, char sep) {
    std::vector<std::string> out;
    for (std::size_t a = 0; a <= s.size();) {
      const std::size_t b = std::min(s.find(sep, a), s.size());
      if (b > a) out.push_back(s.substr(a, b - a));
      a = b + 1;
    }
    return out;
  };
  std::vector<Variant> variants;
  for (const std::string& item : split(env, ';')) {
    Variant v;
    v.name = item;
    const std::vector<std::string> parts = split(item, '+');
    v.options.sample_normals = parts[0];
    for (std::size_t i = 1; i < parts.size(); ++i)
      if (parts[i] == "corr") v.options.correctives.basis_size = 48;
    variants.push_back(v);
  }
  const char* heads = std::getenv("ROM_HEADS");
  const char* seeds = std::getenv("ROM_SEEDS");
  const char* take_env = std::getenv("ROM_TAKE");
  const char* frames_env = std::getenv("ROM_FRAMES");
  const std::string take = take_env != nullptr ? take_env : "alex_rom_3.csv";
  const bool rom = take == "alex_rom_3.csv";
  const int frames = frames_env != nullptr ? std::atoi(frames_env) : rom ? 1344 : 300;
  // "neutral": 60 frames of the neutral face, scored by the largest channel's mean.
  const bool still = take == "neutral";
  const std::vector<Weights> w =
      still ? std::vector<Weights>(60, Weights{}) : Take(take.c_str(), rom ? 10.0 : 30.0, frames);
  ASSERT_FALSE(w.empty());
  for (const std::string& file :
       split(heads != nullptr ? heads : "facecap_plain.glb,facecap_head_generic_mit.glb", ',')) {
    // "avatarK": our own generated person K performing a random take (ROM_ACTIVITY).
    const bool ours = file.rfind("avatar", 0) == 0;
    Result<FaceModel> rig =
        ours ? Result<FaceModel>(MakeAvatar(Generic(), std::atoi(file.c_str() + 6), true))
             : LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
    if (!rig.ok()) GTEST_SKIP() << rig.message();
    const char* activity = std::getenv("ROM_ACTIVITY");
    const std::vector<Weights> own =
        ours ? RandomPerformance(std::atoi(file.c_str() + 6), frames, 30.0,
                                 activity != nullptr ? std::atof(activity) : 0.35)
             : std::vector<Weights>();
    for (const std::string& seed : split(seeds != nullptr ? seeds : "6", ',')) {
      const std::uint64_t s = std::strtoull(seed.c_str(), nullptr, 10);
      const std::vector<Weights>& truth_all = ours ? own : w;
      const std::vector<VariantFigures> fig = TrackVariants(*rig, truth_all, s, variants, true);
      for (std::size_t i = 0; i < fig.size(); ++i) {
        Print(file.c_str(), s, take.c_str(), variants[i], fig[i]);
        if (!still) continue;
        double largest = 0.0;
        for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
          double mean = 0.0;
          for (const Weights& e : fig[i].estimates) mean += e[c] / fig[i].estimates.size();
          largest = std::max(largest, mean);
        }
        std::printf("  neutral's largest channel %.3f\n", largest);
      }
      if (std::getenv("ROM_WINDOWS") != nullptr)
        for (std::size_t a = 0; a + 100 <= truth_all.size(); a += 100) {
          std::printf("  frames %zu-%zu:", a, a + 99);
          const std::vector<Weights> truth(truth_all.begin() + a, truth_all.begin() + a + 100);
          for (const VariantFigures& v : fig) {
            const std::vector<Weights> e(v.estimates.begin() + a, v.estimates.begin() + a + 100);
            std::printf(" %.4f", ScoreLowerFace(truth, e, 0.01).rmse);
          }
          std::printf("\n");
        }
    }
  }
}

}  // namespace
}  // namespace facecast::capture::face::linearisation_test
