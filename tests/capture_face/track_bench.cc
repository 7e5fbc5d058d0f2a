// Per-frame cost of lower-face tracking at 320x240 on one core: lip features (SDM regressor on HOG
// features), the bounded blendshape fit, and both together. Run pinned: taskset -c 0
// capture_face_bench. Frames are rendered once up front (a held-out identity, noise on), then
// replayed in a loop.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <vector>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"

namespace facecast::capture::face {
namespace {

struct Fixture {
  FaceModel avatar;
  std::vector<RgbdFrame> frames;
  std::unique_ptr<FaceTracker> tracker;
  std::unique_ptr<FaceTracker> locked_for_good;  // Baseline: no per-frame pose refinement.
  std::unique_ptr<FaceTracker> unfiltered;       // Baseline: no output filter (temporal model).
  std::unique_ptr<FaceTracker> corrected;        // On-the-fly correctives on (48 modes).
  std::unique_ptr<FaceTracker> neutral_normals;  // Baseline: the neutral's normals at any weights.
  std::unique_ptr<FaceTracker> exact_normals;    // The posed mesh's normals every step.
  std::unique_ptr<LipRegressor> regressor;
  CameraIntrinsics intrinsics;
};

Fixture& Get() {
  static Fixture* f = [] {
    auto* fx = new Fixture;
    fx->avatar = MakeAvatar(GenerateFaceModel(), 4242, true);
    SyntheticCamera camera(fx->avatar, SyntheticCameraOptions{});
    fx->intrinsics = camera.intrinsics();
    const auto performance = RandomPerformance(4242, 60, 30.0);
    fx->frames.resize(performance.size());
    for (std::size_t i = 0; i < performance.size(); ++i)
      camera.Render(performance[i], Eigen::Isometry3f::Identity(), i / 30.0, &fx->frames[i]);
    auto created = FaceTracker::Create(fx->avatar, fx->intrinsics,
                                       NominalCameraFromModel(fx->avatar), TrackerOptions{});
    fx->tracker = std::move(*created);
    fx->tracker->LockPose(fx->frames[0]);
    TrackerOptions fixed;
    fixed.pose_memory_frames = 0;
    auto baseline =
        FaceTracker::Create(fx->avatar, fx->intrinsics, NominalCameraFromModel(fx->avatar), fixed);
    fx->locked_for_good = std::move(*baseline);
    fx->locked_for_good->LockPose(fx->frames[0]);
    TrackerOptions raw;
    raw.output_min_cutoff_hz = 0.0;
    auto unfiltered =
        FaceTracker::Create(fx->avatar, fx->intrinsics, NominalCameraFromModel(fx->avatar), raw);
    fx->unfiltered = std::move(*unfiltered);
    fx->unfiltered->LockPose(fx->frames[0]);
    TrackerOptions learning;
    learning.correctives.basis_size = 48;
    auto corrected = FaceTracker::Create(fx->avatar, fx->intrinsics,
                                         NominalCameraFromModel(fx->avatar), learning);
    fx->corrected = std::move(*corrected);
    fx->corrected->LockPose(fx->frames[0]);
    for (const char* model : {"neutral", "exact"}) {
      TrackerOptions normals;
      normals.sample_normals = model;
      auto t = FaceTracker::Create(fx->avatar, fx->intrinsics, NominalCameraFromModel(fx->avatar),
                                   normals);
      (*t)->LockPose(fx->frames[0]);
      (model[0] == 'n' ? fx->neutral_normals : fx->exact_normals) = std::move(*t);
    }
    const char* source = std::getenv("FACECAST_SOURCE_DIR");
    const std::filesystem::path path =
        std::filesystem::path(source ? source : ".") / "assets/face/facecast_lips.sdm";
    auto reg = LipRegressor::Load(path);
    if (reg.ok()) fx->regressor = std::move(*reg);
    return fx;
  }();
  return *f;
}

bool HaveRegressor(benchmark::State& state) {
  if (Get().regressor) return true;
  state.SkipWithError("assets/face/facecast_lips.sdm not found (set FACECAST_SOURCE_DIR)");
  return false;
}

// The lip regressor from the neutral's landmarks, as a start of `from`.
void LipFeaturesFrom(benchmark::State& state, LipStart from) {
  Fixture& f = Get();
  if (!HaveRegressor(state)) return;
  std::vector<Eigen::Vector2f> start, out;
  f.tracker->ProjectLandmarks(TrackedWeights::Zero(), &start);
  std::size_t i = 0;
  for (auto _ : state) {
    f.regressor->Predict(f.frames[i++ % f.frames.size()].color, start, &out, from);
    benchmark::DoNotOptimize(out.data());
  }
}
// The full cascade (a new face, a lost track; personalize).
void LipFeatures(benchmark::State& state) { LipFeaturesFrom(state, LipStart::kUnknown); }
// The same from a tracked start (LipStart::kTracked, what FindLips asks for): the near cascade,
// against LipFeatures' full cascade in the same process.
void LipFeaturesTracked(benchmark::State& state) { LipFeaturesFrom(state, LipStart::kTracked); }

// The per-frame fit of `tracker` on depth with the neutral's landmarks.
void FitWith(benchmark::State& state, FaceTracker* tracker) {
  std::vector<Eigen::Vector2f> marks;
  tracker->ProjectLandmarks(TrackedWeights::Zero(), &marks);
  TrackResult r;
  std::size_t i = 0;
  for (auto _ : state) {
    tracker->Track(Get().frames[i++ % Get().frames.size()], &marks, &r);
    benchmark::DoNotOptimize(r.x.data());
  }
}
void BlendshapeFit(benchmark::State& state) { FitWith(state, Get().tracker.get()); }
// The same fit with the pose locked for good (no per-frame pose refinement): the baseline.
void BlendshapeFitPoseLocked(benchmark::State& state) {
  FitWith(state, Get().locked_for_good.get());
}
// The same fit without the output filter: what the temporal model costs.
void BlendshapeFitUnfiltered(benchmark::State& state) { FitWith(state, Get().unfiltered.get()); }
// The same fit with the neutral's normals at any weights (TrackerOptions::sample_normals
// "neutral", before issue 9's linearisation fix) and with the posed mesh's normals recomputed every
// step ("exact"): what the default linear normals cost, against BlendshapeFit in the same process.
void BlendshapeFitNeutralNormals(benchmark::State& state) {
  FitWith(state, Get().neutral_normals.get());
}
void BlendshapeFitExactNormals(benchmark::State& state) {
  FitWith(state, Get().exact_normals.get());
}
// The same fit with on-the-fly correctives learning every frame and applied every 5th
// (TrackerOptions::correctives): what they cost, against BlendshapeFit in the same process.
void BlendshapeFitWithCorrectives(benchmark::State& state) {
  FitWith(state, Get().corrected.get());
}

// Lip features and the fit, per frame as the tracker runs them: the lips from the last frame's
// weights through the near cascade (FindLips), then Track.
void FeaturesAndFitWith(benchmark::State& state, FaceTracker* tracker) {
  Fixture& f = Get();
  if (!HaveRegressor(state)) return;
  std::vector<Eigen::Vector2f> start, marks;
  TrackResult r;
  std::size_t i = 0;
  for (auto _ : state) {
    const RgbdFrame& frame = f.frames[i++ % f.frames.size()];
    tracker->ProjectLandmarks(r.x, &start);
    f.regressor->Predict(frame.color, start, &marks, LipStart::kTracked);
    tracker->Track(frame, &marks, &r);
    benchmark::DoNotOptimize(r.x.data());
  }
}
void FeaturesAndFit(benchmark::State& state) {
  Get().tracker->Reset();
  FeaturesAndFitWith(state, Get().tracker.get());
}
// The per-frame total with the correctives on.
void FeaturesAndFitWithCorrectives(benchmark::State& state) {
  FeaturesAndFitWith(state, Get().corrected.get());
}

// Not per frame but per camera and tracker made (and per training image of the lip regressor, one
// SyntheticCamera each): the head frame of the held-out person, its origin found in the mesh (the
// mouth opening's corners), against the same model with no triangles, which leaves the targets'
// part alone (the axes and the lips' motion centroid: what the frame cost before the origin came
// from the mesh).
void HeadFrameOrigin(benchmark::State& state) {
  static const FaceModel person = MakeAvatar(GenerateFaceModel(), 4242, true);
  for (auto _ : state) benchmark::DoNotOptimize(FindHeadFrame(person).model_from_head.data());
}
void HeadFrameTargetsOnly(benchmark::State& state) {
  static const FaceModel bare = [] {
    FaceModel m = MakeAvatar(GenerateFaceModel(), 4242, true);
    m.neutral.indices.clear();
    return m;
  }();
  for (auto _ : state) benchmark::DoNotOptimize(FindHeadFrame(bare).model_from_head.data());
}

#define FACECAST_FACE_BENCH(name) \
  BENCHMARK(name)->Unit(benchmark::kMicrosecond)->Repetitions(9)->ReportAggregatesOnly(true)
FACECAST_FACE_BENCH(LipFeatures);
FACECAST_FACE_BENCH(LipFeaturesTracked);
FACECAST_FACE_BENCH(BlendshapeFit);
FACECAST_FACE_BENCH(BlendshapeFitPoseLocked);
FACECAST_FACE_BENCH(BlendshapeFitUnfiltered);
FACECAST_FACE_BENCH(BlendshapeFitNeutralNormals);
FACECAST_FACE_BENCH(BlendshapeFitExactNormals);
FACECAST_FACE_BENCH(BlendshapeFitWithCorrectives);
FACECAST_FACE_BENCH(FeaturesAndFit);
FACECAST_FACE_BENCH(FeaturesAndFitWithCorrectives);
FACECAST_FACE_BENCH(HeadFrameOrigin);
FACECAST_FACE_BENCH(HeadFrameTargetsOnly);

}  // namespace
}  // namespace facecast::capture::face

BENCHMARK_MAIN();
