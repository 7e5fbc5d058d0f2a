// A real ARKit head (../shared/assets-ref facecap, made neither by nor for the
// project) as a new user would meet the system: its neutral rendered through the headset
// (upper face hidden, seat offset, noise on), the generic model personalised to it, then a
// neutral and a Live Link performance (another wearing) tracked with that personal model on
// depth alone. What it checks is what the personal model gets right; the true-rig test
// (true_rig_test.cc) separates out the pose and the solver.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "face_test_util.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::face {
namespace {

namespace fs = std::filesystem;
using Weights = std::array<float, kChannelCount>;

// The rig through the headset (wearing `seed`) tracked with the personal `face`; with `lips`, the
// lip regressor's landmarks join the depth at TrackerOptions' default (6 px).
std::vector<Weights> Track(const FaceModel& rig, const PersonalFace& face,
                           const std::vector<Weights>& weights, std::uint64_t seed,
                           LipRegressor* lips = nullptr) {
  return TrackThroughHeadset(rig, face.model, face.camera_from_model, weights, seed, lips);
}

struct Figures {
  double neutral_max = 0.0;  // Largest per-channel mean over the neutral frames.
  int neutral_channel = 0;
  double lips_neutral_max = -1.0;  // The same with the lip regressor (-1: no regressor).
  double rmse = 0.0;               // Over the 20 lower channels and the performance frames.
  double correlation = 0.0;        // Mean over the channels that move (truth sd > 0.01).
  int moving = 0;
  double correlation_02 = 0.0;  // The same over the channels with truth sd > 0.02.
  int moving_02 = 0;
};

Figures Measure(const char* file, std::uint64_t seed) {
  Figures fig;
  const fs::path head_path = AssetsRef() / "gltf/facecap" / file;
  const fs::path curves_path = AssetsRef() / "curves/livelinkface/facial.csv";
  Result<FaceModel> rig = LoadFaceModelAny(head_path);
  EXPECT_TRUE(rig.ok()) << rig.message();
  Result<ArkitCurves> curves = LoadArkitCurves(curves_path);
  EXPECT_TRUE(curves.ok()) << curves.message();
  if (!rig.ok() || !curves.ok()) return fig;

  // Personalisation from 10 neutral frames of one wearing.
  SyntheticCamera camera(*rig, Headset(seed));
  std::vector<RgbdFrame> frames(10);
  for (std::size_t f = 0; f < frames.size(); ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  // The committed lip regressor, when the source tree is known: b0's lip line where it finds the
  // lips (what `personalize` does by default), and below the landmark vertices re-picked there.
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  const fs::path sdm = fs::path(source != nullptr ? source : "") / "assets/face/facecast_lips.sdm";
  std::unique_ptr<LipRegressor> lips;
  if (source != nullptr && fs::exists(sdm)) {
    Result<std::unique_ptr<LipRegressor>> loaded = LipRegressor::Load(sdm);
    EXPECT_TRUE(loaded.ok()) << loaded.message();
    if (loaded.ok()) lips = std::move(*loaded);
  }
  PersonalizeOptions options;
  options.lips.regressor = lips.get();
  options.lips.frames = &frames;
  options.lips.k = camera.intrinsics();
  Result<PersonalizeResult> personal =
      Personalize(Generic(), DepthPoints(frames, camera.intrinsics()), options);
  EXPECT_TRUE(personal.ok()) << personal.message();
  if (!personal.ok()) return fig;

  // The neutral, same wearing: every channel should read (near) 0.
  const std::vector<Weights> neutral(30, Weights{});
  const std::vector<Weights> still = Track(*rig, personal->face, neutral, seed);
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double mean = 0.0;
    for (const Weights& e : still) mean += e[c] / still.size();
    if (mean > fig.neutral_max) fig.neutral_max = mean, fig.neutral_channel = c;
  }
  // The same neutral with the committed lip regressor, the landmark vertices re-picked where it
  // finds the lips in the personalisation frames (what `personalize` does by default).
  {
    if (lips != nullptr) {
      PersonalFace adapted = personal->face;
      AdaptLandmarks(*lips, frames, camera.intrinsics(), &adapted);
      const std::vector<Weights> seen = Track(*rig, adapted, neutral, seed, lips.get());
      fig.lips_neutral_max = 0.0;
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
        double mean = 0.0;
        for (const Weights& e : seen) mean += e[c] / seen.size();
        fig.lips_neutral_max = std::max(fig.lips_neutral_max, mean);
      }
    }
  }
  // A performance: 10 s of the Live Link take, another wearing.
  std::vector<Weights> performance(300);
  for (std::size_t f = 0; f < performance.size(); ++f) curves->Sample(f / 30.0, &performance[f]);
  const std::vector<Weights> estimates = Track(*rig, personal->face, performance, seed + 1);
  if (estimates.size() != performance.size()) return fig;
  // "Moving" as true_rig_test and the rigging tests count it (sd > 0.01); sd > 0.02 printed too.
  const LowerFaceScore score = ScoreLowerFace(performance, estimates, /*moving_sd=*/0.01);
  const LowerFaceScore score_02 = ScoreLowerFace(performance, estimates, /*moving_sd=*/0.02);
  fig.rmse = score.rmse;
  fig.correlation = score.correlation;
  fig.moving = score.moving;
  fig.correlation_02 = score_02.correlation;
  fig.moving_02 = score_02.moving;
  std::printf(
      "personalised %s (through the headset, lip line from %d frames; tracked on depth only): "
      "neutral residual %.3f mm; neutral "
      "largest channel %s %.3f (with the lip regressor %.3f); performance RMSE %.4f, mean "
      "correlation %.3f over %d moving channels (sd > 0.01), %.3f over %d (sd > 0.02)\n",
      file, personal->lip_frames, 1000 * personal->neutral_residual_m,
      std::string(kChannels[fig.neutral_channel].name).c_str(), fig.neutral_max,
      fig.lips_neutral_max, fig.rmse, fig.correlation, fig.moving, fig.correlation_02,
      fig.moving_02);
  return fig;
}

void CheckRealHead(const char* file, std::uint64_t seed) {
  if (AssetsRef().empty()) GTEST_SKIP() << "FACECAST_ASSETS_REF not set";
  if (!fs::exists(AssetsRef() / "gltf/facecap" / file) ||
      !fs::exists(AssetsRef() / "curves/livelinkface/facial.csv"))
    GTEST_SKIP() << file << " or the Live Link take is not in " << AssetsRef();
  const Figures fig = Measure(file, seed);
  // The goals are a neutral <= 0.05, RMSE <= 0.08 and a mean correlation >= 0.85. Not reached
  // (capture/face/README.md has the figures and why); these bounds are what the personal model
  // gives now, with a margin, so that a regression shows. With the generator's expressions before
  // they were rebuilt from ARKit's definitions the neutral read 0.10-0.14. Measured now (plain /
  // mit, the head frame's origin at the mouth's corners): neutral 0.030 / 0.025, RMSE 0.113 /
  // 0.130, correlation 0.47 / 0.46 over the 11 channels with truth sd > 0.01 (0.60 / 0.59 over the
  // 9 with sd > 0.02); with the lips' motion centroid as the rigs' origin before: 0.042 / 0.023,
  // 0.104 / 0.137, 0.47 / 0.48 (another wearing, in effect). With b0's lip line from the lips
  // (the default since session 9): neutral 0.019 / 0.030 (with the lip regressor 0.017 / 0.029),
  // RMSE 0.119 / 0.139, correlation 0.44 / 0.42 (0.56 / 0.55): the transferred expressions alone
  // track a little worse on the moved mouth, the rigged ones better (example_rigging_test). Example
  // rigging (example_rigging_test) is what brings these to RMSE 0.05.
  EXPECT_LT(fig.neutral_max, 0.09);
  if (fig.lips_neutral_max >= 0.0) {
    // Measured 0.024 / 0.024 (0.054 / 0.018 before the origin moved; 0.126 / 0.046 when the
    // regressor was first trained on the widened appearance, issue 9 point 3; the command line,
    // other wearings: 0.056 / 0.048): the regressor's 5-7 px on real lips, at 6 px; 0.24 / 0.25 at
    // 2 px.
    EXPECT_LT(fig.lips_neutral_max, 0.15);
  }
  EXPECT_LT(fig.rmse, 0.17);
  EXPECT_GT(fig.correlation, 0.2);
  EXPECT_GE(fig.moving, 10);
}

TEST(RealHead, FacecapPlainPersonalisedThroughTheHeadset) { CheckRealHead("facecap_plain.glb", 5); }

TEST(RealHead, FacecapGenericMitPersonalisedThroughTheHeadset) {
  CheckRealHead("facecap_head_generic_mit.glb", 15);
}

}  // namespace
}  // namespace facecast::capture::face
