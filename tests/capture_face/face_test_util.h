// What the face tests share: the generic face model, generated once per test binary, and a
// synthetic camera without noise, dropout or lighting changes (for tests that want exact truth).
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/channels.h"

namespace facecast::capture::face {

// The developers' folder of third-party assets (FACECAST_ASSETS_REF); empty when absent, and the
// tests that need it skip.
inline std::filesystem::path AssetsRef() {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  return ref != nullptr ? std::filesystem::path(ref) : std::filesystem::path();
}

// Whether the facecap head `file` (gltf/facecap) and the Live Link take `take`
// (curves/livelinkface) are in AssetsRef(): the real-head tests skip without them.
inline bool HaveAssets(const char* file, const char* take) {
  return !AssetsRef().empty() && std::filesystem::exists(AssetsRef() / "gltf/facecap" / file) &&
         std::filesystem::exists(AssetsRef() / "curves/livelinkface" / take);
}

// `frames` weights of a Live Link take in AssetsRef()/curves/livelinkface sampled at `fps` from its
// start; empty (and a test failure naming the file) when it does not load.
inline std::vector<std::array<float, kChannelCount>> LiveLinkTake(const char* take, double fps,
                                                                  int frames) {
  Result<ArkitCurves> curves = LoadArkitCurves(AssetsRef() / "curves/livelinkface" / take);
  EXPECT_TRUE(curves.ok()) << curves.message();
  if (!curves.ok()) return {};
  std::vector<std::array<float, kChannelCount>> w(frames);
  for (int f = 0; f < frames; ++f) curves->Sample(f / fps, &w[f]);
  return w;
}

// A head-mounted camera as a headset seats it: its body hides the face above the rim, and each
// wearing (seed) sits up to 3 mm and 3 degrees off nominal.
inline SyntheticCameraOptions Headset(std::uint64_t seed) {
  SyntheticCameraOptions o;
  o.hmd = true;
  o.seat_mm = 3.0;
  o.seat_deg = 3.0;
  o.seed = seed;
  return o;
}

// Renders `weights` of `rig` through the headset (wearing `seed`) at 30 fps and tracks them with
// `model` from `camera_from_model` (where its headset sits nominally), the pose locked on the first
// frame, TrackerOptions' defaults; with `lips`, the regressor's lips join the depth in the frames
// where FindLips keeps them, and `lost` (when given) counts the frames where it did not.
inline std::vector<std::array<float, kChannelCount>> TrackThroughHeadset(
    const FaceModel& rig, const FaceModel& model, const Eigen::Isometry3f& camera_from_model,
    const std::vector<std::array<float, kChannelCount>>& weights, std::uint64_t seed,
    LipRegressor* lips = nullptr, int* lost = nullptr) {
  SyntheticCamera camera(rig, Headset(seed));
  auto tracker =
      FaceTracker::Create(model, camera.intrinsics(), camera_from_model, TrackerOptions{});
  EXPECT_TRUE(tracker.ok()) << tracker.message();
  std::vector<std::array<float, kChannelCount>> out;
  if (!tracker.ok()) return out;
  RgbdFrame frame;
  TrackResult r;
  std::vector<Eigen::Vector2f> start, marks;
  if (lost != nullptr) *lost = 0;
  for (std::size_t f = 0; f < weights.size(); ++f) {
    camera.Render(weights[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    if (f == 0) (*tracker)->LockPose(frame);
    const std::vector<Eigen::Vector2f>* found = nullptr;
    if (lips != nullptr) {
      found = FindLips(**tracker, *lips, frame, r.x, &start, &marks);
      if (found == nullptr && lost != nullptr) ++*lost;
    }
    (*tracker)->Track(frame, found, &r);
    out.push_back(r.weights);
  }
  return out;
}

inline const FaceModel& Generic() {
  static const FaceModel model = GenerateFaceModel();
  return model;
}

// Our own held-out person: identity 31337 of the generated model with the generic expressions
// transferred onto their face, whom the lip regressor never saw.
inline FaceModel OurPerson31337() { return MakeAvatar(Generic(), 31337, true); }

// The generic model personalised to `frames` neutral frames of `camera` (rendered at 30 fps from
// t = 0, the camera's noise drawn on from there), as a user's first session does.
inline Result<PersonalizeResult> PersonaliseFromNeutral(SyntheticCamera& camera, int frames = 5) {
  std::vector<RgbdFrame> neutral(frames);
  for (int f = 0; f < frames; ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &neutral[f]);
  return Personalize(Generic(), DepthPoints(neutral, camera.intrinsics()), PersonalizeOptions{});
}

inline SyntheticCameraOptions Clean() {
  SyntheticCameraOptions o;
  o.depth_noise_mm = o.grazing_cos = o.dropout = o.light_variation = o.image_noise = 0.0;
  return o;
}

// How per-frame estimates follow the truth over the 20 lower channels: the RMSE over all of them,
// and the mean Pearson correlation over the channels whose truth moves (standard deviation above
// `moving_sd`; a still channel has no correlation).
struct LowerFaceScore {
  double rmse = 0.0;
  double correlation = 0.0;
  int moving = 0;
};
inline LowerFaceScore ScoreLowerFace(const std::vector<std::array<float, kChannelCount>>& truth,
                                     const std::vector<std::array<float, kChannelCount>>& estimates,
                                     double moving_sd) {
  LowerFaceScore score;
  const double n = static_cast<double>(truth.size());
  double sq = 0.0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double mt = 0.0, me = 0.0;
    for (std::size_t f = 0; f < truth.size(); ++f) {
      sq += std::pow(estimates[f][c] - truth[f][c], 2) / (n * kLowerChannelCount);
      mt += truth[f][c] / n;
      me += estimates[f][c] / n;
    }
    double vt = 0.0, ve = 0.0, cov = 0.0;
    for (std::size_t f = 0; f < truth.size(); ++f) {
      vt += std::pow(truth[f][c] - mt, 2);
      ve += std::pow(estimates[f][c] - me, 2);
      cov += (truth[f][c] - mt) * (estimates[f][c] - me);
    }
    if (std::sqrt(vt / n) > moving_sd && ve > 0.0) {
      score.correlation += cov / std::sqrt(vt * ve);
      ++score.moving;
    }
  }
  score.rmse = std::sqrt(sq);
  if (score.moving > 0) score.correlation /= score.moving;
  return score;
}

}  // namespace facecast::capture::face
