// What the correctives' real-head tests share (correctives_real_test.cc): a
// facecap head (../shared/assets-ref) personalised through the headset and rigged from the
// simulated enrolment (example_rigging_measure.h), then a Live Link take in another wearing and a
// neutral held after it, tracked with several tracker variants on the same renders, depth alone.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "example_rigging_measure.h"
#include "face_test_util.h"
#include "facecast/capture/face/correctives.h"
#include "facecast/capture/face/tracker.h"

namespace facecast::capture::face::correctives_test {

using Weights = std::array<float, kChannelCount>;

struct RealFigures {
  LowerFaceScore score;      // The performance, channels with truth sd > 0.01.
  LowerFaceScore score_02;   // sd > 0.02.
  double neutral_max = 0.0;  // Largest per-channel mean over a neutral held after it.
  int neutral_channel = kFirstLowerChannel;
  double corrective_rms_m = 0.0;  // Of the learnt coefficients (all columns).
  double residual_m = 0.0;        // RMS over the frames of each frame's point-to-plane RMS.
};

struct Variant {
  std::string name;
  TrackerOptions options;
  bool true_rig = false;  // Track with the rig itself instead of the personal model.
};

// A real head personalised through the headset (wearing `seed`) and rigged from the simulated
// enrolment (seed + 500), as example_rigging_test does; then `take` (another wearing, seed + 1)
// followed by 60 frames of the neutral, tracked with each variant on depth alone. The neutral's
// figure is the mean over its last 30 frames, so the output filter has settled.
std::vector<RealFigures> MeasureRealHead(const char* file, std::uint64_t seed, const char* take,
                                         double fps, int frames,
                                         const std::vector<Variant>& variants) {
  using namespace rigging_test;
  std::vector<RealFigures> out;
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  Result<ArkitCurves> curves = LoadArkitCurves(AssetsRef() / "curves/livelinkface" / take);
  EXPECT_TRUE(rig.ok()) << rig.message();
  EXPECT_TRUE(curves.ok()) << curves.message();
  if (!rig.ok() || !curves.ok()) return out;
  cv::Mat neutral_depth;
  Result<PersonalizeResult> personal = PersonalizeThroughHeadset(*rig, seed, &neutral_depth);
  EXPECT_TRUE(personal.ok()) << personal.message();
  if (!personal.ok()) return out;
  std::vector<Weights> performed;
  CameraIntrinsics k;
  std::vector<RiggingExample> examples = Enrol(*rig, seed + 500, &performed, &k);
  examples.push_back(NeutralExample(neutral_depth));
  PersonalFace refined = personal->face;
  Result<ExampleRiggingResult> rigged = RigFromExamples(k, examples, refined.camera_from_model,
                                                        ExampleRiggingOptions{}, &refined.model);
  EXPECT_TRUE(rigged.ok()) << rigged.message();
  if (!rigged.ok()) return out;

  std::vector<Weights> weights(frames);
  for (int f = 0; f < frames; ++f) curves->Sample(f / fps, &weights[f]);
  constexpr int kNeutral = 60;
  weights.resize(frames + kNeutral, Weights{});
  SyntheticCamera camera(*rig, Headset(seed + 1));
  std::vector<std::unique_ptr<FaceTracker>> trackers;
  for (const Variant& v : variants) {
    auto t = v.true_rig ? FaceTracker::Create(*rig, camera.intrinsics(),
                                              NominalCameraFromModel(*rig), v.options)
                        : FaceTracker::Create(refined.model, camera.intrinsics(),
                                              refined.camera_from_model, v.options);
    EXPECT_TRUE(t.ok()) << t.message();
    if (!t.ok()) return out;
    trackers.push_back(std::move(*t));
  }
  std::vector<std::vector<Weights>> estimates(variants.size());
  std::vector<double> residual2(variants.size(), 0.0);
  RgbdFrame frame;
  TrackResult r;
  for (std::size_t f = 0; f < weights.size(); ++f) {
    camera.Render(weights[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    for (std::size_t i = 0; i < trackers.size(); ++i) {
      if (f == 0) trackers[i]->LockPose(frame);
      trackers[i]->Track(frame, nullptr, &r);
      estimates[i].push_back(r.weights);
      residual2[i] += r.rms_residual_m * r.rms_residual_m / weights.size();
    }
  }
  const std::vector<Weights> truth(weights.begin(), weights.begin() + frames);
  for (std::size_t i = 0; i < variants.size(); ++i) {
    RealFigures fig;
    const std::vector<Weights> e(estimates[i].begin(), estimates[i].begin() + frames);
    fig.score = ScoreLowerFace(truth, e, 0.01);
    fig.score_02 = ScoreLowerFace(truth, e, 0.02);
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      double mean = 0.0;
      for (int f = frames + kNeutral - 30; f < frames + kNeutral; ++f)
        mean += estimates[i][f][c] / 30.0;
      if (mean > fig.neutral_max) fig.neutral_max = mean, fig.neutral_channel = c;
    }
    fig.residual_m = std::sqrt(residual2[i]);
    const OnlineCorrectives& c = trackers[i]->correctives();
    if (c.active())
      fig.corrective_rms_m = c.applied().norm() / std::sqrt(static_cast<double>(c.fields()));
    std::printf(
        "%s seed %llu %s [%s]: RMSE %.4f, correlation %.3f over %d (%.3f over %d with sd > 0.02), "
        "neutral after it %s %.3f; correctives %.3f mm RMS per column (%d frames learnt); "
        "residual %.3f mm RMS\n",
        file, static_cast<unsigned long long>(seed), take, variants[i].name.c_str(), fig.score.rmse,
        fig.score.correlation, fig.score.moving, fig.score_02.correlation, fig.score_02.moving,
        std::string(kChannels[fig.neutral_channel].name).c_str(), fig.neutral_max,
        1000 * fig.corrective_rms_m / std::sqrt(1.0 * kCorrectiveColumns), c.frames_learned(),
        1000 * std::sqrt(residual2[i]));
    out.push_back(fig);
  }
  if (std::getenv("CORR_CHANNELS") != nullptr)
    for (std::size_t i = 0; i < variants.size(); ++i) {
      const std::vector<Weights> e(estimates[i].begin(), estimates[i].begin() + frames);
      PrintChannels(variants[i].name.c_str(), truth, e);
    }
  return out;
}

}  // namespace facecast::capture::face::correctives_test
