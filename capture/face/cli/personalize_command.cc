// facecast-capture personalize: neutral capture -> FACE.model (b0, B, headset pose).
#include <cstdio>
#include <string>

#include "command.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

int RunPersonalize(int argc, char** argv) {
  std::string sequence, out, face_path;
  std::int64_t frames = 10;
  bool rigid_only = false;
  FlagParser flags(
      argv[0], "--sequence NEUTRAL_DIR --out FACE.model [options]",
      "Builds a user's face model from a neutral capture (a recorded sequence of a still, neutral\n"
      "face): point-to-plane ICP of the mean face to the median depth of the first --frames "
      "frames,\n"
      "alternated with a regularised fit of the identity model, a non-rigid refinement of that "
      "shape\n"
      "to the depth (b0; Laplacian-regularised point-to-plane), then deformation transfer of the\n"
      "generic expressions onto b0 (B). Prints b0's residual against the depth in mm. Writes "
      "FACE.model atomically "
      "(capture/face/README.md).");
  flags.AddString("sequence", &sequence, "NEUTRAL_DIR", "neutral recorded sequence",
                  FlagParser::kRequired);
  flags.AddString("out", &out, "FACE.model", "output", FlagParser::kRequired);
  flags.AddString("face", &face_path, "GENERIC.fcface",
                  "generic model with identity basis (default: generated)");
  flags.AddInt("frames", &frames, "N", "frames to take the median depth of (default 10)");
  flags.AddBool("rigid-only", &rigid_only, "only the ICP (no identity fit, no transfer)");
  std::int64_t refine_rounds = PersonalizeOptions{}.refine.rounds;
  flags.AddInt("refine-rounds", &refine_rounds, "N",
               "non-rigid refinement rounds of b0 to the depth after the identity fit (default 5; "
               "0 = none)");
  bool no_transfer = false;
  flags.AddBool("no-transfer", &no_transfer,
                "keep the generic expression deltas on b0 (no deformation transfer)");
  double refine_smoothness = PersonalizeOptions{}.refine.smoothness_last;
  flags.AddDouble("refine-smoothness", &refine_smoothness, "W",
                  "weight of the smoothness term in the last refinement round (default 1; lower "
                  "follows finer detail and more noise)");
  double rim_margin_mm = PersonalizeOptions{}.rim_margin_m * 1000.0;
  flags.AddDouble("rim-margin-mm", &rim_margin_mm, "MM",
                  "drop depth within MM below the headset's lower rim and above it (the headset "
                  "body's inside, its rim found in the depth; default 3; -1 = keep all depth)");
  bool keep_landmarks = false;
  flags.AddBool("keep-landmarks", &keep_landmarks,
                "keep the generic model's lip landmark vertices (by default they are re-picked "
                "where the lip regressor finds the lips in the neutral frames)");
  std::string regressor_path;
  flags.AddString("regressor", &regressor_path, "LIPS.sdm",
                  "the lip regressor for the landmarks (default: $FACECAST_LIPS or the committed "
                  "assets/face/facecast_lips.sdm)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (frames < 1) return Fail(argv[0], "--frames: expected a positive count (see --help)");
  if (refine_rounds < 0 || refine_rounds > 50)
    return Fail(argv[0], "--refine-rounds: expected 0 to 50");

  FaceModel generic;
  if (face_path.empty()) {
    generic = GenerateFaceModel();
  } else {
    Result<FaceModel> loaded = LoadFaceModelAny(face_path);
    if (!loaded.ok()) return Fail(argv[0], loaded.message());
    generic = std::move(*loaded);
  }
  Result<std::unique_ptr<SequenceReader>> reader = SequenceReader::Open(sequence);
  if (!reader.ok()) return Fail(argv[0], reader.message());
  std::vector<RgbdFrame> neutral;
  for (int i = 0;
       i < (*reader)->frame_count() && static_cast<std::int64_t>(neutral.size()) < frames; ++i) {
    RgbdFrame f;
    if (Status s = (*reader)->Read(i, &f); !s.ok()) {
      std::fprintf(stderr, "personalize: frame %d skipped: %s\n", i, s.message().c_str());
      continue;
    }
    neutral.push_back(f);
  }
  if (neutral.empty()) return Fail(argv[0], sequence + ": no readable frame");
  const auto points = DepthPoints(neutral, (*reader)->intrinsics());
  std::fprintf(stderr, "personalize: %zu depth points from %zu frames\n", points.size(),
               neutral.size());
  PersonalizeOptions options;
  options.fit_identity = !rigid_only && !generic.identity.empty();
  options.transfer_expressions = !no_transfer;
  options.refine.rounds = static_cast<int>(refine_rounds);
  options.refine.smoothness_last = refine_smoothness;
  options.rim_margin_m = rim_margin_mm < 0.0 ? -1.0 : rim_margin_mm * 0.001;
  Result<PersonalizeResult> result = Personalize(generic, points, options);
  if (!result.ok()) return Fail(argv[0], result.message());
  if (result->rim_from_depth) {
    std::fprintf(stderr,
                 "personalize: the headset's rim found in the depth at camera y %.1f mm: %d of %zu "
                 "depth points at or above it (less %.1f mm) dropped\n",
                 result->rim_y_m * 1000.0, result->above_rim_points, points.size(),
                 options.rim_margin_m * 1000.0);
  } else if (options.rim_margin_m >= 0.0) {
    std::fprintf(stderr, "personalize: no headset rim in the depth: every depth point kept\n");
  }
  std::fprintf(stderr, "personalize: ICP fitness %.3f, inlier RMSE %.3f mm; identity",
               result->icp.fitness, result->icp.inlier_rmse * 1000.0);
  for (double a : result->face.identity) std::fprintf(stderr, " %.2f", a);
  std::fprintf(stderr, "\n");
  // The figure a user checks: how far the depth still is from b0, against what the depth's own
  // noise allows.
  std::printf(
      "neutral residual %.3f mm (identity fit %.3f mm, refined over %d vertices; the median "
      "depth's own noise %.3f mm)\n",
      result->neutral_residual_m * 1000.0, result->identity_residual_m * 1000.0,
      result->refined_vertices, MedianDepthNoise(neutral, (*reader)->intrinsics()) * 1000.0);
  std::printf(
      "neutral residual, robust (median |r| / 0.6745, blind to outliers): %.3f mm (identity "
      "fit %.3f mm)\n",
      result->neutral_robust_residual_m * 1000.0, result->identity_robust_residual_m * 1000.0);
  if (!keep_landmarks && !result->face.model.landmarks.empty()) {
    if (regressor_path.empty()) regressor_path = DefaultLipRegressorPath();
    if (regressor_path.empty()) {
      std::fprintf(stderr, "personalize: no lip regressor found: landmark vertices kept\n");
    } else {
      Result<std::unique_ptr<LipRegressor>> regressor = LipRegressor::Load(regressor_path);
      if (!regressor.ok()) return Fail(argv[0], regressor.message());
      const LandmarkAdaptation a =
          AdaptLandmarks(**regressor, neutral, (*reader)->intrinsics(), &result->face);
      std::fprintf(stderr,
                   "personalize: lips (%s) found in %d of %zu frames; %d of %zu landmark vertices "
                   "re-picked, %.2f px -> %.2f px from the lips\n",
                   regressor_path.c_str(), a.frames_used, neutral.size(), a.moved,
                   result->face.model.landmarks.size(), a.mean_offset_px, a.mean_residual_px);
    }
  }
  if (Status s = SavePersonalFace(result->face, out); !s.ok()) return Fail(argv[0], s.message());
  std::fprintf(stderr, "personalize: wrote %s\n", out.c_str());
  return 0;
}

const CommandRegistration kPersonalize{
    {"personalize",
     "neutral RGB-D capture -> personalised FACE.model (ICP, identity fit, transfer)",
     &RunPersonalize}};

}  // namespace
}  // namespace facecast::capture::face
