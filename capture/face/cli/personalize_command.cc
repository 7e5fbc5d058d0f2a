// facecast-capture personalize: neutral capture -> FACE.model (b0, B, headset pose).
#include <algorithm>
#include <cstdio>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "command.h"
#include "facecast/capture/face/example_rigging.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/live/enrolment.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/files.h"
#include "facecast/shared/flags.h"

namespace facecast::capture::face {
namespace {

struct PersonalizeFlags {
  std::string sequence, out, face_path, regressor_path, examples, rig_plot;
  std::int64_t rig_iterations = ExampleRiggingOptions{}.iterations;
  double rig_smoothness = 0.0;  // 0: ExampleRiggingOptions' (or enrol's, from outside).
  std::int64_t frames = 10, refine_rounds = PersonalizeOptions{}.refine.rounds;
  bool rigid_only = false, no_transfer = false, keep_landmarks = false, rig_keep_all = false;
  bool fit_scale = false;
  double identity_limit_sd = 0.0;
  bool no_lip_line = false;
  double refine_smoothness = PersonalizeOptions{}.refine.smoothness_last;
  double rim_margin_mm = PersonalizeOptions{}.rim_margin_m * 1000.0;
  std::int64_t first_frame = 0;
  double outside_cm = 0.0;  // > 0: recorded by `enrol`'s camera outside the headset.
};

std::optional<int> ParsePersonalizeFlags(int argc, char** argv, PersonalizeFlags* f) {
  FlagParser flags(
      argv[0], "--sequence NEUTRAL_DIR --out FACE.model [options]",
      "Builds a user's face model from a neutral capture (a recorded sequence of a still, neutral\n"
      "face): point-to-plane ICP of the mean face to the median depth of the first --frames "
      "frames,\n"
      "alternated with a regularised fit of the identity model, a non-rigid refinement of that "
      "shape\n"
      "to the depth (b0; Laplacian-regularised point-to-plane; its lip line also pulled to where "
      "the lip\n"
      "regressor finds the lips in the neutral frames), then deformation transfer of the\n"
      "generic expressions onto b0 (B). Prints b0's residual against the depth in mm. With\n"
      "--examples, B (and b0) are then refined to the person from prompted enrolment examples\n"
      "(example-based facial rigging: `render --examples` makes such a folder). Writes "
      "FACE.model atomically "
      "(capture/face/README.md).");
  flags.AddString("sequence", &f->sequence, "NEUTRAL_DIR", "neutral recorded sequence",
                  FlagParser::kRequired);
  flags.AddString("out", &f->out, "FACE.model", "output", FlagParser::kRequired);
  flags.AddString("face", &f->face_path, "GENERIC.fcface",
                  "generic model with identity basis (default: generated)");
  flags.AddInt("frames", &f->frames, "N", "frames to take the median depth of (default 10)");
  flags.AddBool("rigid-only", &f->rigid_only, "only the ICP (no identity fit, no transfer)");
  flags.AddBool("fit-scale", &f->fit_scale,
                "also fit a global scale of the face with the identity (printed; off by default, "
                "capture/face/README.md says why)");
  flags.AddDouble("identity-limit-sd", &f->identity_limit_sd, "K",
                  "hold every identity coefficient within K standard deviations (default 0 = "
                  "none; capture/face/README.md has what 4 does on real heads)");
  flags.AddInt("refine-rounds", &f->refine_rounds, "N",
               "non-rigid refinement rounds of b0 to the depth after the identity fit (default 5; "
               "0 = none)");
  flags.AddBool("no-transfer", &f->no_transfer,
                "keep the generic expression deltas on b0 (no deformation transfer)");
  flags.AddDouble("refine-smoothness", &f->refine_smoothness, "W",
                  "weight of the smoothness term in the last refinement round (default 1; lower "
                  "follows finer detail and more noise)");
  flags.AddDouble("rim-margin-mm", &f->rim_margin_mm, "MM",
                  "drop depth within MM below the headset's lower rim and above it (the headset "
                  "body's inside, its rim found in the depth; default 3; -1 = keep all depth)");
  flags.AddBool("keep-landmarks", &f->keep_landmarks,
                "keep the generic model's lip landmark vertices (by default they are re-picked "
                "where the lip regressor finds the lips in the neutral frames)");
  flags.AddBool("no-lip-line", &f->no_lip_line,
                "refine b0 to the depth alone (by default its lip line is also pulled to where the "
                "lip regressor finds the lips in the neutral frames, before the expressions are "
                "transferred: depth hardly shows where the lips meet)");
  flags.AddString("regressor", &f->regressor_path, "LIPS.sdm",
                  "the lip regressor for the landmarks (default: $FACECAST_LIPS or the committed "
                  "assets/face/facecast_lips.sdm)");
  flags.AddString("examples", &f->examples, "DIR",
                  "enrolment examples: a recorded sequence with DIR/prompts.csv (the prompted "
                  "weights per example's frames; capture/face/README.md): refines the expressions "
                  "to the person (example-based facial rigging)");
  flags.AddString("rig-plot", &f->rig_plot, "PNG",
                  "--examples: also draw the examples' point-to-plane residual per alternation");
  flags.AddInt("rig-iterations", &f->rig_iterations, "N",
               "--examples: alternations of weights and expressions (default 5)");
  flags.AddDouble("rig-smoothness", &f->rig_smoothness, "W",
                  "--examples: weight of the corrections' Laplacian regulariser (default 3, "
                  "with --outside-camera-cm enrol's 30; lower follows the examples closer, and "
                  "their noise)");
  flags.AddBool("rig-keep-all", &f->rig_keep_all,
                "--examples: keep every correction whole (the evidence test off: each correction "
                "is otherwise kept, band by band of smoothness, only as far as it explains more "
                "than fitting the examples' noise would; off, a model that is already right "
                "learns that noise)");
  flags.AddInt("first-frame", &f->first_frame, "N",
               "the neutral frames start at frame N of the sequence (default 0)");
  flags.AddDouble("outside-camera-cm", &f->outside_cm, "CM",
                  "the sequence (and --examples) come from `enrol --record`: its camera outside "
                  "the headset, about CM from the mouth, seeing the whole face. The face is found "
                  "there as enrol finds it (capture/live), the landmark vertices are kept, and "
                  "the examples' pose lock starts from that camera; enrol's report gives the "
                  "command");
  if (auto exit = flags.Parse(argc, argv)) return exit;
  if (f->first_frame < 0) return Fail(argv[0], "--first-frame: expected a frame number >= 0");
  if (f->outside_cm != 0.0 && !(f->outside_cm >= 20 && f->outside_cm <= 150))
    return Fail(argv[0], "--outside-camera-cm: expected 20 to 150 (enrol's --camera-distance-cm)");
  if (f->rig_iterations < 0 || f->rig_iterations > 50)
    return Fail(argv[0], "--rig-iterations: expected 0 to 50");
  if (!(f->rig_smoothness >= 0))
    return Fail(argv[0], "--rig-smoothness: expected a positive weight");
  if (f->rig_smoothness == 0.0)
    f->rig_smoothness =
        f->outside_cm > 0.0 ? live::kOutsideRigSmoothness : ExampleRiggingOptions{}.smoothness;
  if (f->frames < 1) return Fail(argv[0], "--frames: expected a positive count (see --help)");
  if (f->refine_rounds < 0 || f->refine_rounds > 50)
    return Fail(argv[0], "--refine-rounds: expected 0 to 50");
  return std::nullopt;
}

// The first --frames readable frames of the neutral sequence (a bad one is reported and skipped).
Result<std::vector<RgbdFrame>> ReadNeutralFrames(SequenceReader& reader, std::int64_t frames,
                                                 const std::string& sequence,
                                                 std::int64_t first = 0) {
  std::vector<RgbdFrame> neutral;
  for (int i = static_cast<int>(first);
       i < reader.frame_count() && static_cast<std::int64_t>(neutral.size()) < frames; ++i) {
    RgbdFrame frame;
    if (Status s = reader.Read(i, &frame); !s.ok()) {
      std::fprintf(stderr, "personalize: frame %d skipped: %s\n", i, s.message().c_str());
      continue;
    }
    neutral.push_back(frame);
  }
  if (neutral.empty()) return Status::Error(sequence + ": no readable frame");
  return neutral;
}

// The rim, the ICP and the residuals: the figures a user checks are how far the depth still is
// from b0, against what the depth's own noise allows.
void ReportPersonalize(const PersonalizeResult& result, const PersonalizeOptions& options,
                       std::size_t points, double depth_noise_m) {
  if (result.rim_from_depth) {
    std::fprintf(stderr,
                 "personalize: the headset's rim found in the depth at camera y %.1f mm: %d of %zu "
                 "depth points at or above it (less %.1f mm) dropped\n",
                 result.rim_y_m * 1000.0, result.above_rim_points, points,
                 options.rim_margin_m * 1000.0);
  } else if (options.rim_margin_m >= 0.0) {
    std::fprintf(stderr, "personalize: no headset rim in the depth: every depth point kept\n");
  }
  std::fprintf(stderr, "personalize: ICP fitness %.3f, inlier RMSE %.3f mm; identity",
               result.icp.fitness, result.icp.inlier_rmse * 1000.0);
  for (double a : result.face.identity) std::fprintf(stderr, " %.2f", a);
  std::fprintf(stderr, "; scale %.4f\n", result.scale);
  std::printf(
      "neutral residual %.3f mm (identity fit %.3f mm, refined over %d vertices; the median "
      "depth's own noise %.3f mm)\n",
      result.neutral_residual_m * 1000.0, result.identity_residual_m * 1000.0,
      result.refined_vertices, depth_noise_m * 1000.0);
  std::printf(
      "neutral residual, robust (median |r| / 0.6745, blind to outliers): %.3f mm (identity "
      "fit %.3f mm)\n",
      result.neutral_robust_residual_m * 1000.0, result.identity_robust_residual_m * 1000.0);
}

// The lip regressor of --regressor (or the default one); null when there is none.
Result<std::unique_ptr<LipRegressor>> LoadLips(PersonalizeFlags& f) {
  if (f.regressor_path.empty()) f.regressor_path = DefaultLipRegressorPath();
  if (f.regressor_path.empty()) return std::unique_ptr<LipRegressor>();
  return LipRegressor::Load(f.regressor_path);
}

// The landmark vertices re-picked where the lip regressor finds the lips in the neutral frames.
Status AdaptToLips(PersonalizeFlags& f, LipRegressor* regressor,
                   const std::vector<RgbdFrame>& neutral, const CameraIntrinsics& intrinsics,
                   PersonalFace* face) {
  if (regressor == nullptr) {
    std::fprintf(stderr, "personalize: no lip regressor found: landmark vertices kept\n");
    return Status::Ok();
  }
  const LandmarkAdaptation a = AdaptLandmarks(*regressor, neutral, intrinsics, face);
  std::fprintf(stderr,
               "personalize: lips (%s) found in %d of %zu frames; %d of %zu landmark vertices "
               "re-picked, %.2f px -> %.2f px from the lips\n",
               f.regressor_path.c_str(), a.frames_used, neutral.size(), a.moved,
               face->model.landmarks.size(), a.mean_offset_px, a.mean_residual_px);
  return Status::Ok();
}

// --rig-plot: the examples' RMS residual (mm) after each alternation (0 = the transferred B), with
// its axes and the values written at the points.
Status PlotRigResidual(const std::vector<double>& residual_m, const std::string& png) {
  constexpr int kW = 640, kH = 400, kLeft = 70, kRight = 20, kTop = 50, kBottom = 60;
  cv::Mat image(kH, kW, CV_8UC3, cv::Scalar(255, 255, 255));
  const double top = 1000.0 * *std::max_element(residual_m.begin(), residual_m.end()) * 1.1;
  const int n = static_cast<int>(residual_m.size());
  auto x = [&](int i) { return kLeft + (n > 1 ? i * (kW - kLeft - kRight) / (n - 1) : 0); };
  auto y = [&](double mm) {
    return kH - kBottom - static_cast<int>(mm / top * (kH - kTop - kBottom));
  };
  auto text = [&](const std::string& t, cv::Point at, double scale) {
    cv::putText(image, t, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_8);
  };
  cv::rectangle(image, {kLeft, kTop}, {kW - kRight, kH - kBottom}, cv::Scalar(0, 0, 0), 1);
  text("example rigging: the examples' point-to-plane RMS per alternation", {kLeft, 30}, 0.5);
  text("alternation (0 = transferred expressions)", {kLeft + 120, kH - 15}, 0.45);
  text("mm", {10, kTop - 14}, 0.45);
  char label[32];
  for (int g = 0; g <= 4; ++g) {
    const double mm = top * g / 4.0;
    cv::line(image, {kLeft, y(mm)}, {kW - kRight, y(mm)}, cv::Scalar(225, 225, 225), 1);
    std::snprintf(label, sizeof label, "%.2f", mm);
    text(label, {10, y(mm) + 5}, 0.4);
  }
  for (int i = 0; i < n; ++i) {
    std::snprintf(label, sizeof label, "%d", i);
    text(label, {x(i) - 4, kH - kBottom + 18}, 0.4);
    const cv::Point p(x(i), y(1000.0 * residual_m[i]));
    if (i > 0)
      cv::line(image, {x(i - 1), y(1000.0 * residual_m[i - 1])}, p, cv::Scalar(200, 80, 0), 2);
    cv::circle(image, p, 4, cv::Scalar(200, 80, 0), cv::FILLED);
    std::snprintf(label, sizeof label, "%.3f", 1000.0 * residual_m[i]);
    text(label, {p.x - 20, p.y - 10}, 0.4);
  }
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", image, bytes)) return Status::Error(png + ": PNG encoding failed");
  return WriteFileAtomically(png, std::string(bytes.begin(), bytes.end()));
}

// --examples: the personal expressions refined from the prompted examples, with what changed.
// The neutral frames personalize fitted b0 to join the examples as one more neutral (prompt 0):
// measured on the facecap heads, the neutral then reads 0.092 / 0.063 instead of 0.074 / 0.109.
Status RigToExamples(const PersonalizeFlags& f, const std::vector<RgbdFrame>& neutral,
                     const CameraIntrinsics& neutral_intrinsics, PersonalFace* face,
                     const Eigen::Isometry3f* outside_camera_from_model = nullptr) {
  CameraIntrinsics k;
  Result<std::vector<RiggingExample>> examples = LoadRiggingExamples(f.examples, &k);
  if (!examples.ok()) return examples.status();
  std::fprintf(stderr, "personalize: %zu enrolment examples from %s\n", examples->size(),
               f.examples.c_str());
  if (neutral_intrinsics.width == k.width && neutral_intrinsics.height == k.height &&
      neutral_intrinsics.fx == k.fx && neutral_intrinsics.fy == k.fy &&
      neutral_intrinsics.cx == k.cx && neutral_intrinsics.cy == k.cy) {
    RiggingExample e;
    e.name = "neutral (--sequence)";
    e.depth = MedianDepthImage(neutral);
    examples->push_back(std::move(e));
  } else {
    std::fprintf(stderr,
                 "personalize: the neutral sequence has other intrinsics than the examples: not "
                 "used as an example\n");
  }
  // enrol's camera sees the whole face and the head moves in front of it: as enrol rigs (its
  // prompts' upper face held, each rest the start and prior of its hold's pose).
  ExampleRiggingOptions options =
      outside_camera_from_model ? live::OutsideRiggingOptions() : ExampleRiggingOptions{};
  options.iterations = static_cast<int>(f.rig_iterations);
  options.smoothness = f.rig_smoothness;
  options.shrink_to_evidence = !f.rig_keep_all;
  Result<ExampleRiggingResult> rig = RigFromExamples(
      k, *examples,
      outside_camera_from_model ? *outside_camera_from_model : face->camera_from_model, options,
      &face->model);
  if (!rig.ok()) return rig.status();
  std::fprintf(stderr, "personalize: examples' weights as estimated (prompted -> estimated):\n");
  for (std::size_t e = 0; e < examples->size(); ++e) {
    std::string line;
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      const float p = (*examples)[e].prompt[c], w = rig->weights[e][c];
      if (p <= 0.0f && w < 0.05f) continue;
      char cell[96];
      std::snprintf(cell, sizeof cell, " %s %.2f->%.2f", std::string(kChannels[c].name).c_str(), p,
                    w);
      line += cell;
    }
    std::fprintf(stderr, "  %-14s%s\n", (*examples)[e].name.c_str(), line.c_str());
  }
  std::fprintf(stderr,
               "personalize: expressions refined over %d vertices (b0 moved %.3f mm RMS); "
               "magnitude refined / transferred:",
               rig->free_vertices, 1000.0 * rig->neutral_correction_rms_m);
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
    std::fprintf(stderr, " %s %.2f", std::string(kChannels[c].name).c_str(),
                 rig->magnitude_ratio[c]);
  std::fprintf(stderr, "\n");
  std::printf("examples' residual %.3f mm with the transferred expressions -> %.3f mm refined\n",
              1000.0 * rig->residual_m.front(), 1000.0 * rig->residual_m.back());
  if (!f.rig_plot.empty()) {
    FACECAST_RETURN_IF_ERROR(PlotRigResidual(rig->residual_m, f.rig_plot));
    std::fprintf(stderr, "personalize: wrote %s (the examples' residual per alternation)\n",
                 f.rig_plot.c_str());
  }
  return Status::Ok();
}

int RunPersonalize(int argc, char** argv) {
  PersonalizeFlags f;
  if (auto exit = ParsePersonalizeFlags(argc, argv, &f)) return *exit;
  FaceModel generic;
  if (f.face_path.empty()) {
    generic = GenerateFaceModel();
  } else {
    Result<FaceModel> loaded = LoadFaceModelAny(f.face_path);
    if (!loaded.ok()) return Fail(argv[0], loaded.message());
    generic = std::move(*loaded);
  }
  Result<std::unique_ptr<SequenceReader>> reader = SequenceReader::Open(f.sequence);
  if (!reader.ok()) return Fail(argv[0], reader.message());
  Result<std::vector<RgbdFrame>> neutral =
      ReadNeutralFrames(**reader, f.frames, f.sequence, f.first_frame);
  if (!neutral.ok()) return Fail(argv[0], neutral.message());
  const auto points = DepthPoints(*neutral, (*reader)->intrinsics());
  std::fprintf(stderr, "personalize: %zu depth points from %zu frames\n", points.size(),
               neutral->size());
  PersonalizeOptions options;
  options.fit_identity = !f.rigid_only && !generic.identity.empty();
  options.transfer_expressions = !f.no_transfer;
  options.fit_scale = f.fit_scale;
  options.identity_limit_sd = f.identity_limit_sd;
  options.refine.rounds = static_cast<int>(f.refine_rounds);
  options.refine.smoothness_last = f.refine_smoothness;
  options.rim_margin_m = f.rim_margin_mm < 0.0 ? -1.0 : f.rim_margin_mm * 0.001;
  // The lip regressor: b0's lip line (unless --no-lip-line) and the landmark vertices (unless
  // --keep-landmarks). From outside, enrol uses neither.
  std::unique_ptr<LipRegressor> lips;
  if (f.outside_cm <= 0.0 && (!f.no_lip_line || !f.keep_landmarks)) {
    Result<std::unique_ptr<LipRegressor>> loaded = LoadLips(f);
    if (!loaded.ok()) return Fail(argv[0], loaded.message());
    lips = std::move(*loaded);
  }
  if (lips != nullptr && !f.no_lip_line) {
    options.lips.regressor = lips.get();
    options.lips.frames = &*neutral;
    options.lips.k = (*reader)->intrinsics();
  }
  std::optional<Eigen::Isometry3f> outside;
  Result<PersonalizeResult> result = Status::Error("not personalised");
  if (f.outside_cm > 0.0) {
    // As `enrol` personalises from its outside camera (live::PersonalizeFromOutside).
    live::OutsidePersonalizeOptions oo;
    oo.camera_distance_m = f.outside_cm / 100.0;
    oo.personalize = options;
    Result<live::OutsideFace> found =
        live::PersonalizeFromOutside(generic, *neutral, (*reader)->intrinsics(), oo);
    if (!found.ok()) return Fail(argv[0], found.message());
    outside = found->outside_camera_from_model;
    result = found->details;
    result->face = found->face;
    f.keep_landmarks = true;  // enrol keeps them: the regressor is not used from outside.
  } else {
    result = Personalize(generic, points, options);
  }
  if (!result.ok()) return Fail(argv[0], result.message());
  ReportPersonalize(*result, options, points.size(),
                    MedianDepthNoise(*neutral, (*reader)->intrinsics()));
  if (options.lips.regressor != nullptr) {
    if (result->lip_frames > 0) {
      std::fprintf(stderr,
                   "personalize: lip line: lips found in %d of %zu frames; b0's landmarks %.2f px "
                   "-> %.2f px from them\n",
                   result->lip_frames, neutral->size(), result->lip_before_px,
                   result->lip_after_px);
    } else {
      std::fprintf(stderr,
                   "personalize: lip line: the lips were not found in the neutral frames (fewer "
                   "than %d confident): b0 refined to the depth alone\n",
                   options.lips.min_frames);
    }
  }
  if (!f.keep_landmarks && !result->face.model.landmarks.empty()) {
    Status s = AdaptToLips(f, lips.get(), *neutral, (*reader)->intrinsics(), &result->face);
    if (!s.ok()) return Fail(argv[0], s.message());
  }
  if (!f.examples.empty()) {
    Status s = RigToExamples(f, *neutral, (*reader)->intrinsics(), &result->face,
                             outside ? &*outside : nullptr);
    if (!s.ok()) return Fail(argv[0], s.message());
  }
  if (Status s = SavePersonalFace(result->face, f.out); !s.ok()) return Fail(argv[0], s.message());
  std::fprintf(stderr, "personalize: wrote %s\n", f.out.c_str());
  return 0;
}

const CommandRegistration kPersonalize{
    {"personalize",
     "neutral RGB-D capture -> personalised FACE.model (ICP, identity fit, transfer)",
     &RunPersonalize}};

}  // namespace
}  // namespace facecast::capture::face
