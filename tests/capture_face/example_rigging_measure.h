// What the example-rigging tests share (example_rigging_test.cc, example_rigging_rom_test.cc): the
// simulated enrolment, tracking several models on the same renders, and the measurement on a
// real ARKit head (../shared/assets-ref facecap): personalised from 10 neutral frames through the
// headset, refined from the simulated enrolment, then a neutral (the personalisation's wearing) and
// a Live Link take (another wearing) tracked on depth alone with the transferred-only model, the
// refined one and the true rig.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "face_test_util.h"
#include "facecast/capture/face/example_rigging.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/rig_comparison.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::face::rigging_test {

namespace fs = std::filesystem;
using Weights = std::array<float, kChannelCount>;

// The simulated enrolment: every prompt of LowerFacePrompts() held for `frames` frames, performed
// imprecisely (PerformPrompt), each example its own wearing of the headset (seed + 1000 + i);
// `noise_free`: no depth noise nor dropout (the 1 mm depth steps remain); `rest`: each example
// also holds the relaxed face before it in its wearing (the enrolment script's rest between
// prompts, `frames` frames, RiggingExample::rest_depth).
inline std::vector<RiggingExample> Enrol(const FaceModel& person, std::uint64_t seed,
                                         std::vector<Weights>* performed, CameraIntrinsics* k,
                                         int frames = 3, bool noise_free = false,
                                         bool rest = true) {
  std::mt19937_64 rng(seed);
  std::vector<RiggingExample> examples;
  performed->clear();
  for (std::size_t i = 0; i < LowerFacePrompts().size(); ++i) {
    const ExamplePrompt& prompt = LowerFacePrompts()[i];
    const Weights truth = PerformPrompt(prompt, rng);
    SyntheticCameraOptions wearing = Headset(seed + 1000 + i);
    if (noise_free) wearing.depth_noise_mm = wearing.dropout = 0.0;
    SyntheticCamera camera(person, wearing);
    *k = camera.intrinsics();
    std::vector<RgbdFrame> held(frames);
    for (int f = 0; f < frames; ++f)
      camera.Render(truth, Eigen::Isometry3f::Identity(), f / 30.0, &held[f]);
    RiggingExample e;
    e.name = prompt.name;
    e.prompt = prompt.weights;
    e.depth = MedianDepthImage(held);
    if (rest) {
      std::vector<RgbdFrame> relaxed(frames);
      for (int f = 0; f < frames; ++f)
        camera.Render(Weights{}, Eigen::Isometry3f::Identity(), (frames + f) / 30.0, &relaxed[f]);
      e.rest_depth = MedianDepthImage(relaxed);
    }
    examples.push_back(std::move(e));
    performed->push_back(truth);
  }
  return examples;
}

// The committed lip regressor (assets/face/facecast_lips.sdm), loaded once; null (and a test
// failure) when it does not load.
inline LipRegressor* CommittedLips() {
  static const std::unique_ptr<LipRegressor> lips = [] {
    Result<std::unique_ptr<LipRegressor>> r = LipRegressor::Load(
        std::filesystem::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm");
    EXPECT_TRUE(r.ok()) << r.message();
    return r.ok() ? std::move(*r) : nullptr;
  }();
  return lips.get();
}

// Personalize() from 10 neutral frames of `person` through the headset (wearing `seed`); with
// `lip_line`, b0's lip line refined to where the committed regressor finds the lips in them (what
// `personalize` does), else to the depth alone.
inline Result<PersonalizeResult> PersonalizeThroughHeadset(const FaceModel& person,
                                                           std::uint64_t seed,
                                                           cv::Mat* neutral_depth = nullptr,
                                                           Eigen::Isometry3f* true_pose = nullptr,
                                                           bool lip_line = false) {
  SyntheticCamera camera(person, Headset(seed));
  if (true_pose != nullptr) *true_pose = camera.CameraFromModel();
  std::vector<RgbdFrame> frames(10);
  for (std::size_t f = 0; f < frames.size(); ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  if (neutral_depth != nullptr) *neutral_depth = MedianDepthImage(frames);
  PersonalizeOptions options;
  if (lip_line) {
    options.lips.regressor = CommittedLips();
    options.lips.frames = &frames;
    options.lips.k = camera.intrinsics();
  }
  Result<PersonalizeResult> r =
      Personalize(Generic(), DepthPoints(frames, camera.intrinsics()), options);
  if (r.ok() && lip_line)
    std::printf("personalised: lip line from %d frames, b0's landmarks %.2f -> %.2f px from them\n",
                r->lip_frames, r->lip_before_px, r->lip_after_px);
  return r;
}

// The personalisation's own neutral frames as one more example (prompt 0), as
// `personalize --examples` adds them.
inline RiggingExample NeutralExample(const cv::Mat& depth) {
  RiggingExample e;
  e.name = "neutral (personalisation)";
  e.depth = depth;
  return e;
}

// Our own generated person 5001 (its expressions the generic ones transferred: the truth is in the
// model's span) as a user meets the rigging: personalised from 10 neutral frames through the
// headset, then the simulated enrolment (`enrol_seed`, 5002 in the tests) with the
// personalisation's neutral as its last example (performed: all zero). `true_poses`: the renderer's
// pose of each example in the personal model's frame (the oracle of the pose lock).
struct OwnPersonEnrolment {
  FaceModel person;
  PersonalizeResult personal;
  std::vector<RiggingExample> examples;
  std::vector<Weights> performed;
  CameraIntrinsics k;
  std::vector<Eigen::Isometry3f> true_poses;
};
inline Result<OwnPersonEnrolment> PersonaliseAndEnrolOwnPerson(std::uint64_t enrol_seed = 5002,
                                                               bool noise_free = false,
                                                               bool lip_line = false) {
  OwnPersonEnrolment out;
  out.person = MakeAvatar(Generic(), 5001, /*transfer_expressions=*/true);
  cv::Mat neutral_depth;
  Eigen::Isometry3f person_pose;
  Result<PersonalizeResult> personal =
      PersonalizeThroughHeadset(out.person, 5001, &neutral_depth, &person_pose, lip_line);
  if (!personal.ok()) return Status::Error(personal.message());
  out.personal = std::move(*personal);
  out.examples = Enrol(out.person, enrol_seed, &out.performed, &out.k, 3, noise_free);
  const Eigen::Isometry3f person_to_personal =
      person_pose.inverse() * out.personal.face.camera_from_model;
  for (std::size_t e = 0; e < out.examples.size(); ++e) {
    out.true_poses.push_back(
        SyntheticCamera(out.person, Headset(enrol_seed + 1000 + e)).CameraFromModel() *
        person_to_personal);
  }
  out.examples.push_back(NeutralExample(neutral_depth));
  out.performed.push_back(Weights{});
  out.true_poses.push_back(out.personal.face.camera_from_model);
  return out;
}

// Tracks `weights` rendered of `rig` (wearing `seed`) with each of `faces` at once, depth alone.
inline std::vector<std::vector<Weights>> TrackAll(const FaceModel& rig,
                                                  const std::vector<const PersonalFace*>& faces,
                                                  const std::vector<Weights>& weights,
                                                  std::uint64_t seed) {
  SyntheticCamera camera(rig, Headset(seed));
  std::vector<std::unique_ptr<FaceTracker>> trackers;
  for (const PersonalFace* face : faces) {
    auto t = FaceTracker::Create(face->model, camera.intrinsics(), face->camera_from_model,
                                 TrackerOptions{});
    EXPECT_TRUE(t.ok()) << t.message();
    if (!t.ok()) return {};
    trackers.push_back(std::move(*t));
  }
  std::vector<std::vector<Weights>> out(faces.size());
  RgbdFrame frame;
  TrackResult r;
  for (std::size_t f = 0; f < weights.size(); ++f) {
    camera.Render(weights[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    for (std::size_t i = 0; i < trackers.size(); ++i) {
      if (f == 0) trackers[i]->LockPose(frame);
      trackers[i]->Track(frame, nullptr, &r);
      out[i].push_back(r.weights);
    }
  }
  return out;
}

// Our own person's held-out random performance (300 frames, wearing 5004) tracked with its
// transferred and its refined model, and with the true one.
struct OwnPersonScores {
  LowerFaceScore transferred, refined, exact;
};
inline OwnPersonScores ScoreOwnPerson(const FaceModel& person, const PersonalFace& transferred,
                                      const PersonalFace& refined) {
  PersonalFace truth;
  truth.model = person;
  truth.camera_from_model = NominalCameraFromModel(person);
  const std::vector<Weights> performance = RandomPerformance(5003, 300, 30.0);
  const auto estimates = TrackAll(person, {&transferred, &refined, &truth}, performance, 5004);
  EXPECT_EQ(estimates.size(), 3u);
  if (estimates.size() != 3u) return {};
  return {ScoreLowerFace(performance, estimates[0], 0.02),
          ScoreLowerFace(performance, estimates[1], 0.02),
          ScoreLowerFace(performance, estimates[2], 0.02)};
}

// The README's per-channel table: bias, RMS and correlation ("nan": the channel does not move,
// truth sd <= 0.01).
inline void PrintChannels(const char* what, const std::vector<Weights>& truth,
                          const std::vector<Weights>& estimate) {
  std::printf("%s per channel: | channel | bias | RMS | correlation |\n", what);
  const double n = static_cast<double>(truth.size());
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double bias = 0.0, sq = 0.0, mt = 0.0, me = 0.0;
    for (std::size_t f = 0; f < truth.size(); ++f) {
      bias += (estimate[f][c] - truth[f][c]) / n;
      sq += std::pow(estimate[f][c] - truth[f][c], 2) / n;
      mt += truth[f][c] / n;
      me += estimate[f][c] / n;
    }
    double vt = 0.0, ve = 0.0, cov = 0.0;
    for (std::size_t f = 0; f < truth.size(); ++f) {
      vt += std::pow(truth[f][c] - mt, 2);
      ve += std::pow(estimate[f][c] - me, 2);
      cov += (truth[f][c] - mt) * (estimate[f][c] - me);
    }
    const double corr = std::sqrt(vt / n) > 0.01 && ve > 0 ? cov / std::sqrt(vt * ve) : NAN;
    std::printf("  | %s | %+.3f | %.3f | %.2f |\n", std::string(kChannels[c].name).c_str(), bias,
                std::sqrt(sq), corr);
  }
}

// Per channel, the transferred and the refined expressions against the rig's own targets over what
// the camera sees of the personalisation's wearing (rig_comparison.h): error / rig, cosine and
// magnitude ours / rig.
inline void PrintAgainstRig(const FaceModel& rig, const Eigen::Isometry3f& rig_pose,
                            const CameraIntrinsics& k, const PersonalFace& transferred,
                            const PersonalFace& refined) {
  const RigComparisonOptions o;
  Result<RigComparison> a =
      CompareModelWithRig(transferred.model, transferred.camera_from_model.cast<double>(), rig,
                          rig_pose.cast<double>(), k, o);
  Result<RigComparison> b = CompareModelWithRig(
      refined.model, refined.camera_from_model.cast<double>(), rig, rig_pose.cast<double>(), k, o);
  EXPECT_TRUE(a.ok()) << a.message();
  EXPECT_TRUE(b.ok()) << b.message();
  if (!a.ok() || !b.ok()) return;
  std::printf(
      "against the rig's targets (%d / %d vertices; b0 %.3f -> %.3f mm from the rig's neutral): "
      "| channel | transferred error/rig | cosine | ours/rig | normal error/rig | ours/rig | "
      "refined error/rig | cosine | ours/rig | normal error/rig | ours/rig |\n",
      a->vertices, b->vertices, 1000 * a->neutral_error_rms_m, 1000 * b->neutral_error_rms_m);
  double sums[6] = {};
  for (std::size_t i = 0; i < a->channels.size() && i < b->channels.size(); ++i) {
    const ChannelComparison& x = a->channels[i];
    const ChannelComparison& y = b->channels[i];
    std::printf("  | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f |\n",
                std::string(kChannels[x.channel].name).c_str(), x.error_rms_m / x.rig_rms_m,
                x.cosine, x.ours_rms_m / x.rig_rms_m, x.normal_error_rms_m / x.normal_rig_rms_m,
                x.normal_ours_rms_m / x.normal_rig_rms_m, y.error_rms_m / y.rig_rms_m, y.cosine,
                y.ours_rms_m / y.rig_rms_m, y.normal_error_rms_m / y.normal_rig_rms_m,
                y.normal_ours_rms_m / y.normal_rig_rms_m);
    sums[4] += x.normal_error_rms_m / x.normal_rig_rms_m / a->channels.size();
    sums[5] += y.normal_error_rms_m / y.normal_rig_rms_m / b->channels.size();
    sums[0] += x.error_rms_m / x.rig_rms_m / a->channels.size();
    sums[1] += x.cosine / a->channels.size();
    sums[2] += y.error_rms_m / y.rig_rms_m / b->channels.size();
    sums[3] += y.cosine / b->channels.size();
  }
  std::printf(
      "  mean error/rig, cosine, normal error/rig: transferred %.3f, %.3f, %.3f; refined %.3f, "
      "%.3f, %.3f\n",
      sums[0], sums[1], sums[4], sums[2], sums[3], sums[5]);
}

// How well the weights step recovers what the examples performed: RMSE of the estimated weights
// and of the prompts against the performed ones, per channel over all examples.
inline void PrintWeightRecovery(const std::vector<RiggingExample>& examples,
                                const std::vector<Weights>& performed,
                                const ExampleRiggingResult& rigged) {
  std::printf("examples' weights RMSE per channel (estimated / prompt):");
  double all_e = 0.0, all_p = 0.0;
  const std::size_t n = std::min(performed.size(), examples.size());
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double se = 0.0, sp = 0.0;
    for (std::size_t e = 0; e < n; ++e) {
      se += std::pow(rigged.weights[e][c] - performed[e][c], 2);
      sp += std::pow(examples[e].prompt[c] - performed[e][c], 2);
    }
    all_e += se, all_p += sp;
    std::printf(" %s %.3f/%.3f", std::string(kChannels[c].name).c_str(), std::sqrt(se / n),
                std::sqrt(sp / n));
  }
  std::printf("\n  all: %.3f / %.3f\n", std::sqrt(all_e / (n * kLowerChannelCount)),
              std::sqrt(all_p / (n * kLowerChannelCount)));
}

struct Score {
  LowerFaceScore score;      // Channels that move: truth sd > 0.01 (as true_rig_test).
  LowerFaceScore score_02;   // The same over the channels with truth sd > 0.02.
  double neutral_max = 0.0;  // Largest per-channel mean over the neutral frames.
  int neutral_channel = kFirstLowerChannel;
};

// The three models' figures on one take: [0] transferred only, [1] refined, [2] the true rig.
struct HeadFigures {
  std::array<Score, 3> model;
  double residual_before = 0.0, residual_after = 0.0;  // The examples', metres.
  bool ok = false;
};

inline HeadFigures MeasureHead(const char* file, std::uint64_t seed, const char* take, double fps,
                               int frames, const ExampleRiggingOptions& options = {},
                               bool lip_line = false) {
  HeadFigures fig;
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  Result<ArkitCurves> curves = LoadArkitCurves(AssetsRef() / "curves/livelinkface" / take);
  EXPECT_TRUE(rig.ok()) << rig.message();
  EXPECT_TRUE(curves.ok()) << curves.message();
  if (!rig.ok() || !curves.ok()) return fig;
  cv::Mat neutral_depth;
  Eigen::Isometry3f rig_pose;
  Result<PersonalizeResult> personal =
      PersonalizeThroughHeadset(*rig, seed, &neutral_depth, &rig_pose, lip_line);
  EXPECT_TRUE(personal.ok()) << personal.message();
  if (!personal.ok()) return fig;

  // The enrolment: the rig's own targets at the prompts, performed imprecisely, each its own
  // wearing; the prompts are LowerFacePrompts(), never the take's weights.
  std::vector<Weights> performed;
  CameraIntrinsics k;
  std::vector<RiggingExample> examples = Enrol(*rig, seed + 500, &performed, &k);
  examples.push_back(NeutralExample(neutral_depth));
  performed.push_back(Weights{});
  PersonalFace refined = personal->face;
  const std::clock_t start = std::clock();
  Result<ExampleRiggingResult> rigged =
      RigFromExamples(k, examples, refined.camera_from_model, options, &refined.model);
  const double cpu_s = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
  EXPECT_TRUE(rigged.ok()) << rigged.message();
  if (!rigged.ok()) return fig;
  fig.residual_before = rigged->residual_m.front();
  fig.residual_after = rigged->residual_m.back();
  PrintAgainstRig(*rig, rig_pose, k, personal->face, refined);
  PrintWeightRecovery(examples, performed, *rigged);
  PersonalFace true_rig;
  true_rig.model = *rig;
  true_rig.camera_from_model = NominalCameraFromModel(*rig);
  const std::vector<const PersonalFace*> faces = {&personal->face, &refined, &true_rig};

  // The neutral, the personalisation's wearing: every channel should read (near) 0.
  const auto still = TrackAll(*rig, faces, std::vector<Weights>(30, Weights{}), seed);
  // The take, another wearing.
  std::vector<Weights> performance(frames);
  for (int f = 0; f < frames; ++f) curves->Sample(f / fps, &performance[f]);
  const auto estimates = TrackAll(*rig, faces, performance, seed + 1);
  if (still.size() != faces.size() || estimates.size() != faces.size()) return fig;
  for (std::size_t i = 0; i < faces.size(); ++i) {
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      double mean = 0.0;
      for (const Weights& e : still[i]) mean += e[c] / still[i].size();
      if (mean > fig.model[i].neutral_max)
        fig.model[i].neutral_max = mean, fig.model[i].neutral_channel = c;
    }
    fig.model[i].score = ScoreLowerFace(performance, estimates[i], /*moving_sd=*/0.01);
    fig.model[i].score_02 = ScoreLowerFace(performance, estimates[i], /*moving_sd=*/0.02);
  }
  fig.ok = true;

  std::printf(
      "%s, %s (%d frames at %.0f fps): %zu examples' residual %.3f -> %.3f mm, %.1f s CPU; "
      "magnitude refined/transferred:",
      file, take, frames, fps, examples.size(), 1000 * fig.residual_before,
      1000 * fig.residual_after, cpu_s);
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
    std::printf(" %.2f", rigged->magnitude_ratio[c]);
  std::printf("; b0 moved %.3f mm RMS\n", 1000 * rigged->neutral_correction_rms_m);
  const char* names[] = {"transferred", "refined", "true rig"};
  for (std::size_t i = 0; i < faces.size(); ++i) {
    std::printf(
        "  %-11s neutral largest %s %.3f; RMSE %.4f, mean correlation %.3f over %d (sd > 0.01), "
        "%.3f over %d (sd > 0.02)\n",
        names[i], std::string(kChannels[fig.model[i].neutral_channel].name).c_str(),
        fig.model[i].neutral_max, fig.model[i].score.rmse, fig.model[i].score.correlation,
        fig.model[i].score.moving, fig.model[i].score_02.correlation, fig.model[i].score_02.moving);
  }
  PrintChannels("refined", performance, estimates[1]);
  PrintChannels("true rig", performance, estimates[2]);
  PrintChannels("transferred", performance, estimates[0]);
  return fig;
}

using face::HaveAssets;  // face_test_util.h

}  // namespace facecast::capture::face::rigging_test
