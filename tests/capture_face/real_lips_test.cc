// The lip regressor on real scanned ARKit heads it was not trained on (../shared/assets-ref
// facecap, made neither by nor for the project; FACECAST_ASSETS_REF, skipped without it): the
// committed regressor's landmark error and the confidence's separation of good and bad fits on
// held-out renders of each head (issue 9 point 3), and what a user gains by adding a textured head
// of their own to training (`train-lips --head`).
//
// The truth on a real head is its 18 lip landmarks as FindLipLandmarks defines them on its own
// geometry and albedo (lip_landmarks.h): points on the head's own mesh, driven by its own targets.
// The older truth (TransferLipLandmarks: the vertices nearest the generated face's landmarks) is
// measured beside it on the same renders.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "face_test_util.h"
#include "facecast/capture/face/landmark_transfer.h"
#include "facecast/capture/face/lip_landmarks.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::face {
namespace {

namespace fs = std::filesystem;

fs::path FacecapHead(const char* file) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  if (ref == nullptr) return {};
  const fs::path path = fs::path(ref) / "gltf/facecap" / file;
  return fs::exists(path) ? path : fs::path();
}

// Held-out renders of `head`: `images` with the lips visible, as many hidden by an occluder.
std::vector<LipTrainingSample> HeldOut(const LipHead& head, int images, bool varied,
                                       std::uint64_t seed, bool near = false) {
  LipDataOptions o;
  o.near_start_fraction = near ? 1.0 : 0.0;  // Near starts are predicted as LipStart::kTracked.
  o.images = images;
  o.starts_per_image = 1;
  o.first_identity = seed;
  o.vary_appearance = varied;
  auto samples = RenderLipHeadSamples(head, o);
  o.occluded_fraction = 1.0;
  auto hidden = RenderLipHeadSamples(head, o);
  samples.insert(samples.end(), hidden.begin(), hidden.end());
  return samples;
}

void Print(const char* what, const LipEvaluation& e) {
  std::printf(
      "%-44s %5.2f -> %5.2f px (p90 %5.2f), confidence %.2f, found %3.0f %% (%.2f px), AUC "
      "fit<4px %.2f, hidden found %3.0f %%, AUC hidden %.2f\n",
      what, e.start_px, e.mean_px, e.p90_px, e.confidence, 100 * e.found, e.found_mean_px,
      e.fit_auc, 100 * e.hidden_found, e.hidden_auc);
}

TEST(RealLips, TheCommittedRegressorOnHeldOutRealHeads) {
  const fs::path sdm = fs::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Load(sdm);
  ASSERT_TRUE(reg.ok()) << reg.message();
  int tested = 0;
  for (const char* file : {"facecap_plain.glb", "facecap_head_generic_mit.glb"}) {
    const fs::path path = FacecapHead(file);
    if (path.empty()) continue;
    Result<LipHead> head = LoadLipHead(Generic(), path);
    ASSERT_TRUE(head.ok()) << head.message();
    EXPECT_EQ(head->landmarks_from, "geometry") << file << " has a mouth opening";
    Result<LipHead> transferred = LoadLipHead(Generic(), path, LipLandmarkDefinition::kTransfer);
    ASSERT_TRUE(transferred.ok()) << transferred.message();
    // The same renders (same seeds, same weights) under both definitions of the truth.
    const LipEvaluation before =
        EvaluateLipRegressor(**reg, HeldOut(*transferred, 40, false, 910000));
    const LipEvaluation e = EvaluateLipRegressor(**reg, HeldOut(*head, 40, false, 910000));
    Print((std::string(file) + ", transferred truth").c_str(), before);
    Print((std::string(file) + ", geometric truth").c_str(), e);
    std::printf("%-44s bias %.2f px (transferred %.2f)\n", file, e.bias_px, before.bias_px);
    ++tested;
    // Bounds with a margin over what the committed regressor measures (capture/face/README.md):
    // against the geometric truth 6.28 / 6.92 px (p90 8.8 / 11.6), found 50 / 52 % (the previous,
    // version-2 regressor: 7.01 / 7.75 px, p90 12.7 / 16.7, found 35 / 45 %); against the
    // transferred 6.04 / 6.93 px. From these far starts (the head's jitter unknown) the issue's
    // ~3-4 px is not reached; from starts as the tracker gives them it is (the test below).
    EXPECT_LT(e.bias_px, before.bias_px);
    EXPECT_LT(e.mean_px, 0.87 * e.start_px);
    EXPECT_LT(e.mean_px, 7.3);
    EXPECT_LT(e.p90_px, 13.0);
    EXPECT_GT(e.found, 0.4);
    EXPECT_LT(e.hidden_found, 0.1);  // Hidden lips are (nearly) never taken for lips.
    EXPECT_GT(e.hidden_auc, 0.9);
    // Among visible lips the confidence tells a 4 px fit from a worse one on real heads only a
    // little better than chance (AUC 0.45-0.62 measured; 0.79 on our own faces), so no bound on
    // fit_auc; what it must do is not make the fits it accepts worse than all of them.
    if (e.found > 0.0) {
      EXPECT_LT(e.found_mean_px, e.mean_px);
    }
    // From starts as a tracker gives them (about a pixel off) the near cascade makes them better
    // (measured on these 40: 1.46 -> 1.33 px plain, 1.80 -> 1.60 px mit, found 50 / 75 %; on
    // train-lips' 200: 1.34 -> 1.26, 1.64 -> 1.46); the version-3 file, without one, made them
    // worse (200 renders: -> 2.55 / 2.16 px).
    const LipEvaluation near = EvaluateLipRegressor(**reg, HeldOut(*head, 40, false, 910000, true));
    Print((std::string(file) + ", near starts").c_str(), near);
    EXPECT_LT(near.mean_px, near.start_px) << file << ": the regressor made near starts worse";
    EXPECT_LT(near.hidden_found, 0.1);
  }
  if (tested == 0) GTEST_SKIP() << "FACECAST_ASSETS_REF/gltf/facecap not found";
}

// A user's own textured head in training (LipDataOptions with RenderLipHeadSamples, what
// `train-lips --head` does): on new renders of that head (other weights, lighting, seats) the
// error drops against the same regressor trained without it. Both regressors are small (150
// generated images, 100 of the head) so that the test stays short; the committed one never sees a
// real head.
TEST(RealLips, AHeadOfOnesOwnInTrainingFindsItsLips) {
  const fs::path path = FacecapHead("facecap_head_generic_mit.glb");
  if (path.empty()) GTEST_SKIP() << "FACECAST_ASSETS_REF/gltf/facecap not found";
  Result<LipHead> head = LoadLipHead(Generic(), path);
  ASSERT_TRUE(head.ok()) << head.message();
  ASSERT_FALSE(head->texture.empty()) << "facecap_head_generic_mit.glb carries a texture";
  LipDataOptions data;
  data.images = 150;
  data.vary_appearance = true;
  data.occluded_fraction = 0.15;
  data.far_start_fraction = 0.15;
  auto generated = RenderLipTrainingSamples(Generic(), data);
  Result<std::unique_ptr<LipRegressor>> without = LipRegressor::Train(generated, {});
  ASSERT_TRUE(without.ok()) << without.message();
  LipDataOptions own = data;
  own.images = 100;
  own.first_identity = 2000;
  auto more = RenderLipHeadSamples(*head, own);
  generated.insert(generated.end(), more.begin(), more.end());
  Result<std::unique_ptr<LipRegressor>> with = LipRegressor::Train(generated, {});
  ASSERT_TRUE(with.ok()) << with.message();
  const auto test = HeldOut(*head, 40, false, 910000);
  const LipEvaluation a = EvaluateLipRegressor(**without, test);
  const LipEvaluation b = EvaluateLipRegressor(**with, test);
  Print("generated only, on facecap_head_generic_mit", a);
  Print("with the head in training, on new renders", b);
  // Measured 8.92 -> 6.42 px with the head's geometric landmarks (5.55 px with the transferred
  // ones as its labels, same renders).
  EXPECT_LT(b.mean_px, a.mean_px - 1.0);
  EXPECT_LT(b.mean_px, 7.2);
  EXPECT_GT(b.found, a.found);
  EXPECT_LT(b.hidden_found, 0.1);
}

using Weights = std::array<float, kChannelCount>;

// The true rig with the regressor on (its landmarks defined on it) against depth alone: a neutral
// (60 frames) and 10 s of `facial.csv` (another wearing), the true-rig test's wearings.
TEST(RealLips, TheTrueRigWithTheRegressorAgainstDepthAlone) {
  const fs::path curves_path = AssetsRef() / "curves/livelinkface/facial.csv";
  if (AssetsRef().empty() || !fs::exists(curves_path))
    GTEST_SKIP() << "FACECAST_ASSETS_REF/curves/livelinkface/facial.csv not found";
  const fs::path sdm = fs::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Load(sdm);
  ASSERT_TRUE(reg.ok()) << reg.message();
  Result<ArkitCurves> curves = LoadArkitCurves(curves_path);
  ASSERT_TRUE(curves.ok()) << curves.message();
  std::vector<Weights> performance(300);
  for (std::size_t f = 0; f < performance.size(); ++f) curves->Sample(f / 30.0, &performance[f]);
  const std::vector<Weights> neutral(60, Weights{});
  int tested = 0;
  for (const auto& [file, seed] :
       {std::pair("facecap_plain.glb", 11), std::pair("facecap_head_generic_mit.glb", 21)}) {
    const fs::path path = FacecapHead(file);
    if (path.empty()) continue;
    Result<FaceModel> rig = LoadFaceModelAny(path);
    ASSERT_TRUE(rig.ok()) << rig.message();
    Result<LipLandmarks> found = FindLipLandmarks(*rig);
    ASSERT_TRUE(found.ok()) << found.message();
    FaceModel model = *rig;
    model.landmarks = found->vertices;
    double largest[2] = {0.0, 0.0}, rmse[2] = {0.0, 0.0};
    for (int with_lips = 0; with_lips < 2; ++with_lips) {
      LipRegressor* lips = with_lips ? reg->get() : nullptr;
      int lost_still = 0, lost_moving = 0;
      const auto still = TrackThroughHeadset(*rig, model, NominalCameraFromModel(model), neutral,
                                             seed, lips, &lost_still);
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
        double mean = 0.0;
        for (const Weights& e : still) mean += e[c] / still.size();
        largest[with_lips] = std::max(largest[with_lips], mean);
      }
      const auto moving = TrackThroughHeadset(*rig, model, NominalCameraFromModel(model),
                                              performance, seed + 1, lips, &lost_moving);
      ASSERT_EQ(moving.size(), performance.size());
      const LowerFaceScore score = ScoreLowerFace(performance, moving, /*moving_sd=*/0.01);
      rmse[with_lips] = score.rmse;
      std::printf(
          "true rig %s, %s: neutral largest channel %.3f (lips not found in %d/60), facial.csv "
          "RMSE %.4f, correlation %.3f (lips not found in %d/300)\n",
          file, with_lips ? "with the regressor" : "depth alone", largest[with_lips], lost_still,
          score.rmse, score.correlation, lost_moving);
    }
    // Measured with the lips: neutral 0.008 (plain) / 0.013 (mit), RMSE 0.0259 / 0.0252, against
    // depth alone's 0.009 / 0.009 and 0.0259 / 0.0257; the previous regressor (version 2, same
    // build) read 0.031 / 0.011 and 0.0283 / 0.0259, the lips unfound in 67 / 164 of 300 frames.
    // Issue 9 point 0's goals: 0.02 and 0.03. The lips no longer cost the true rig anything; they
    // cannot gain much where depth alone already puts the landmarks within 0.5-0.7 px.
    EXPECT_LT(largest[1], 0.02) << file;
    EXPECT_LT(rmse[1], 0.03) << file;
    EXPECT_LT(rmse[1], rmse[0] + 0.001) << file << ": the lips cost the performance";
    ++tested;
  }
  if (tested == 0) GTEST_SKIP() << "FACECAST_ASSETS_REF/gltf/facecap not found";
}

// What the regressor is given in tracking and what it makes of it: the true rig (its landmarks
// defined on it) tracking 10 s of facial.csv through the headset, the start shape projected at the
// previous frame's weights through the locked pose (FindLips), against the rendered truth. A
// tracker's start is far nearer than the held-out sets' (their starts do not know the headset's
// seat), so this is the error that decides whether the lips help.
TEST(RealLips, TheRegressorFromTheStartsTheTrackerGives) {
  const fs::path curves_path = AssetsRef() / "curves/livelinkface/facial.csv";
  if (AssetsRef().empty() || !fs::exists(curves_path))
    GTEST_SKIP() << "FACECAST_ASSETS_REF/curves/livelinkface/facial.csv not found";
  const fs::path sdm = fs::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Load(sdm);
  ASSERT_TRUE(reg.ok()) << reg.message();
  Result<ArkitCurves> curves = LoadArkitCurves(curves_path);
  ASSERT_TRUE(curves.ok()) << curves.message();
  int tested = 0;
  for (const auto& [file, seed] :
       {std::pair("facecap_plain.glb", 12), std::pair("facecap_head_generic_mit.glb", 22)}) {
    const fs::path path = FacecapHead(file);
    if (path.empty()) continue;
    Result<FaceModel> rig = LoadFaceModelAny(path);
    ASSERT_TRUE(rig.ok()) << rig.message();
    Result<LipLandmarks> found = FindLipLandmarks(*rig);
    ASSERT_TRUE(found.ok()) << found.message();
    rig->landmarks = found->vertices;
    SyntheticCamera camera(*rig, Headset(seed));
    auto tracker = FaceTracker::Create(*rig, camera.intrinsics(), NominalCameraFromModel(*rig),
                                       TrackerOptions{});
    ASSERT_TRUE(tracker.ok()) << tracker.message();
    RgbdFrame frame;
    TrackResult r;
    std::vector<Eigen::Vector2f> start, marks;
    double start_px = 0.0, result_px = 0.0, found_px = 0.0;
    int frames = 0, lips_found = 0, better = 0;
    for (int f = 0; f < 300; ++f) {
      Weights w;
      curves->Sample(f / 30.0, &w);
      camera.Render(w, Eigen::Isometry3f::Identity(), f / 30.0, &frame);
      if (f == 0) (*tracker)->LockPose(frame);
      const std::vector<Eigen::Vector2f>* lips =
          FindLips(**tracker, **reg, frame, r.x, &start, &marks);
      if (f >= 10) {  // After the pose has settled.
        const double s = MeanLandmarkError(start, camera.landmarks());
        const double e = MeanLandmarkError(marks, camera.landmarks());
        start_px += s;
        result_px += e;
        better += e < s ? 1 : 0;
        if (lips != nullptr) {
          ++lips_found;
          found_px += e;
        }
        ++frames;
      }
      (*tracker)->Track(frame, lips, &r);
    }
    std::printf(
        "%s, true rig tracking facial.csv: start (previous frame's weights) %.2f px -> regressor "
        "%.2f px, better in %d/%d frames; found in %d (%.2f px)\n",
        file, start_px / frames, result_px / frames, better, frames, lips_found,
        lips_found ? found_px / lips_found : 0.0);
    // FindLips starts the near cascade (LipStart::kTracked), trained on the near starts alone.
    // Version 3 (no near cascade: the full one, its coarse first stages trained for large steps)
    // measured 0.51 / 0.65 px -> 1.08 / 1.60 px, found in 275 / 250 of 290 frames; now 0.48 /
    // 0.56 -> 0.76 / 0.76 px, found in 283 / 181. These starts (the true rig: depth alone puts
    // the landmarks within 0.5 px) are better than the regressor's own precision on real lips
    // (about 0.75 px), so it still does not beat them; from the held-out near starts (1.2-1.6 px)
    // it does (the test above).
    EXPECT_LT(result_px / frames, 0.95) << file;
    EXPECT_GT(lips_found, 0.5 * frames) << file;
    ++tested;
  }
  if (tested == 0) GTEST_SKIP() << "FACECAST_ASSETS_REF/gltf/facecap not found";
}

}  // namespace
}  // namespace facecast::capture::face
