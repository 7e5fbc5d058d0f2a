// What the correctives' real-head test (correctives_real_test.cc) and the sweep tool
// (correctives_sweep.cc, build/bin/capture_face_correctives_sweep) share: a facecap head
// (../shared/assets-ref) personalised through the headset and rigged from the simulated enrolment
// (example_rigging_measure.h), then a Live Link take in another wearing and a neutral held after
// it, tracked with several tracker variants on the same renders, depth alone.
#pragma once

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

// The rigged model and the true rig, each with correctives off and on (K 48): the test's variants
// and the sweep's default (its --variants "0;48;rig;rig:48").
inline std::vector<Variant> OffAndOn() {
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

// What a measurement reports besides its figures: each variant's per-channel table (stdout), and
// its progress (a line per stage and every 60 frames tracked) to `progress` when not null.
struct MeasureReport {
  bool channels = false;
  std::FILE* progress = nullptr;
};

// A real head personalised through the headset (wearing `seed`) and rigged from the simulated
// enrolment (seed + 500), as example_rigging_test does; then `take` (another wearing, seed + 1)
// followed by 60 frames of the neutral, tracked with each variant on depth alone. The neutral's
// figure is the mean over its last 30 frames, so the output filter has settled. Prints a line of
// figures per variant (stdout); fails with what went wrong (a file that does not load, a
// personalisation or rigging that fails).
inline Result<std::vector<RealFigures>> MeasureRealHead(const char* file, std::uint64_t seed,
                                                        const char* take, double fps, int frames,
                                                        const std::vector<Variant>& variants,
                                                        const MeasureReport& report = {}) {
  using namespace rigging_test;
  std::vector<RealFigures> out;
  auto progress = [&](const char* what, int done = -1, int total = 0) {
    if (report.progress == nullptr) return;
    std::fprintf(report.progress, "%s seed %llu %s: %s", file,
                 static_cast<unsigned long long>(seed), take, what);
    if (done >= 0) std::fprintf(report.progress, " %d/%d", done, total);
    std::fprintf(report.progress, "\n");
    std::fflush(report.progress);
  };
  const fs::path head_path = AssetsRef() / "gltf/facecap" / file;
  const fs::path take_path = AssetsRef() / "curves/livelinkface" / take;
  Result<FaceModel> rig = LoadFaceModelAny(head_path);
  if (!rig.ok()) return Status::Error(head_path.string() + ": " + rig.message());
  Result<ArkitCurves> curves = LoadArkitCurves(take_path);
  if (!curves.ok()) return curves.status();  // Its message names the file.
  progress("personalising through the headset (10 neutral frames)");
  cv::Mat neutral_depth;
  Result<PersonalizeResult> personal = PersonalizeThroughHeadset(*rig, seed, &neutral_depth);
  if (!personal.ok()) return Status::Error("personalising: " + personal.message());
  progress("rigging from the simulated enrolment");
  std::vector<Weights> performed;
  CameraIntrinsics k;
  std::vector<RiggingExample> examples = Enrol(*rig, seed + 500, &performed, &k);
  examples.push_back(NeutralExample(neutral_depth));
  PersonalFace refined = personal->face;
  Result<ExampleRiggingResult> rigged = RigFromExamples(k, examples, refined.camera_from_model,
                                                        ExampleRiggingOptions{}, &refined.model);
  if (!rigged.ok()) return Status::Error("rigging from the examples: " + rigged.message());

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
    if (!t.ok()) return Status::Error("variant '" + v.name + "': " + t.message());
    trackers.push_back(std::move(*t));
  }
  std::vector<std::vector<Weights>> estimates(variants.size());
  std::vector<double> residual2(variants.size(), 0.0);
  RgbdFrame frame;
  TrackResult r;
  for (std::size_t f = 0; f < weights.size(); ++f) {
    if (f % 60 == 0)
      progress("tracking frame", static_cast<int>(f), static_cast<int>(weights.size()));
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
  if (report.channels)
    for (std::size_t i = 0; i < variants.size(); ++i) {
      const std::vector<Weights> e(estimates[i].begin(), estimates[i].begin() + frames);
      PrintChannels(variants[i].name.c_str(), truth, e);
    }
  return out;
}

}  // namespace facecast::capture::face::correctives_test
