// Example-based facial rigging (Li, Weise & Pauly 2010, "Example-based facial rigging"), offline,
// once per person after personalize: the person holds K prompted expressions in front of the
// headset camera (the prompt's weights are known, the person performs them imprecisely), and the
// personal model's lower-face expressions B (deformation-transferred generic ones) are corrected
// to that person's shape and magnitude. Alternating:
//   weights (and the example's headset pose) given B: per example, bounded Gauss-Newton on the 20
//     lower weights and the 6 pose parameters (with a rest, RiggingExample::rest_depth, the pose
//     is locked on the rest and held), point-to-plane to the example's depth (projective
//     association of the vertices the model's own z-buffer shows, Geman-McClure weights), weights
//     in [0, 1], regularised toward the prompt;
//   B given the weights: b0 and, per channel c, its scale (fitted in least squares, free_scale)
//     and then a correction D_c of its per-vertex displacements
//     over the vertices the examples see and c moves, minimising the same point-to-plane
//     residuals of every example that uses c (weight over min_weight), plus s ||L D_c||^2 (L the
//     mesh's uniform graph Laplacian: the refined B_c keeps the transferred one's Laplacian
//     coordinates, the paper's regularisation toward the generic rig, and a smooth correction)
//     and an anchor ||D_c||^2; one sparse LDLT per channel (block Gauss-Seidel over the channels,
//     the other channels' corrections held). b0 is corrected the same way (every example's
//     coefficient 1; a neutral example holds it), or the neutral's own misfit would be learnt
//     into every expression and read back as expressions on a neutral.
//   The scale of each channel is the one thing examples cannot tell (x B = (x/s)(s B)): the
//     weights' prior toward the prompts and the transferred B's magnitude settle it (or, with
//     scale_from_prompts, the prompts alone).
// Per-frame tracking is untouched: the result is an ordinary FaceModel (same mesh, new B).
// Thread-safety: pure functions.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <opencv2/core.hpp>
#include <random>
#include <string>
#include <vector>

#include "facecast/capture/face/face_model.h"
#include "facecast/capture/face/rgbd.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {

using ChannelWeights = std::array<float, kChannelCount>;

// One prompted expression: what the person is asked to hold (the lower channels count).
struct ExamplePrompt {
  std::string name;
  ChannelWeights weights{};
};
// The enrolment prompts for the lower face: the neutral face (all 0), each of the 20 lower
// channels at full weight
// (mouthClose with jawOpen at 0.5: lips together, jaw open, as ARKit defines it), then a few
// combinations people make (both-sided smile, frown, stretch; an "O"; lips in). Fixed, made from
// the channels' meaning alone (never from any performance).
const std::vector<ExamplePrompt>& LowerFacePrompts();

// A person performing a prompt imprecisely (for simulated enrolment): every prompted channel at
// prompt x U(min_fraction, 1), plus a bleed of U(0, max_bleed) x the prompted weight into related
// channels (the mirror side, and one neighbour: jawOpen -> lowerDown, funnel <-> pucker, ...).
struct PerformanceNoise {
  double min_fraction = 0.6;
  double max_bleed = 0.12;
};
ChannelWeights PerformPrompt(const ExamplePrompt& prompt, std::mt19937_64& rng,
                             const PerformanceNoise& noise = {});

// One recorded example: the depth of the held expression (16-bit, depth_unit_m steps; e.g. the
// per-pixel median over the hold's frames, MedianDepthImage) and the prompt that asked for it.
struct RiggingExample {
  std::string name;
  ChannelWeights prompt{};
  cv::Mat depth;  // CV_16UC1, the intrinsics' size.
  // Optional (empty: none): the relaxed, neutral face in the same wearing (e.g. the median of the
  // rest before the hold, which the enrolment script has between its prompts). The example's
  // pose is then locked on it, with b0 (which personalize fitted), and held: on the expression
  // itself the pose cannot be told from the expression's unknown shape (on the facecap heads the
  // examples' poses, locked and refined on the expression, ended 0.9-1.3 mm from the renderer's,
  // B learnt that, and the correlation of a take fell from 0.86-0.89 to 0.62-0.81;
  // capture/face/README.md, "Where the correlation goes"). Where the head may move between the
  // rest and the hold (a camera not on the head: enrol's), the rest's pose is instead the start
  // and prior of the example's own (ExampleRiggingOptions::rest_prior_deg / rest_prior_mm).
  cv::Mat rest_depth;
};
// The per-pixel median of the frames' depth (holes where most frames have none).
cv::Mat MedianDepthImage(const std::vector<RgbdFrame>& frames);

struct ExampleRiggingOptions {
  int iterations = 5;              // Alternations of weights and B.
  int weight_steps = 4;            // Gauss-Newton steps per example per alternation.
  double prompt_sigma = 0.3;       // Weights regularised toward the prompt with this sigma ...
  double unprompted_sigma = 0.02;  // ... (the channels the prompt leaves at 0: toward 0) ...
  double depth_sigma_m = 0.001;    // ... against point-to-plane residuals with this one.
  double robust_scale_m = 0.0025;  // Geman-McClure scale of the residuals.
  double max_gap_m = 0.006;        // Projective association rejected beyond this distance.
  double smoothness = 3.0;         // s: weight of ||L D_c||^2 against the data (metres^2).
  double anchor = 0.02;            // Weight of ||D_c||^2 per vertex.
  int free_rings = 2;  // The corrections live on the vertices the examples see and these rings.
  // An example informs channel c when its weight on c is above this: a channel that only bleeds
  // into an example (a few hundredths) would learn that example's other misfits, amplified.
  double min_weight = 0.25;
  // The first alternations hold every example's weights at its prompt (the pose is still
  // fitted): B first learns the person's expressions as prompted, and only a B near them can
  // tell how each example was performed (estimated against the transferred B, the weights soak up
  // its shape errors and come out further from the performed ones than the prompts are).
  int prompted_alternations = 0;
  // Each channel's scale set from the prompts (FixScale: the estimated weights agree with the
  // prompts in least squares); false (the default: measured better on the facecap heads) leaves
  // it to the weights' prior and the transferred B's magnitude.
  bool scale_from_prompts = false;
  // b0's correction learnt from the neutral examples alone (prompt all 0) when there are any,
  // instead of from every example (the default: with the weights near the performed ones,
  // measured better on the facecap heads, capture/face/README.md).
  bool neutral_from_neutral_examples = false;
  // Per channel and alternation, the scale of B_c (and of its reference, the transferred
  // expression the Laplacian regulariser measures from) fitted to the examples in least squares
  // before the correction: the regulariser holds the shape, not the size.
  bool free_scale = true;
  // Each correction (b0's and every channel's, the whole of it from the reference) kept as far as
  // the examples support it beyond their floor, band by band of smoothness: the correction fitted
  // at smoothness s, s r, s r^2, ... (r = evidence_band_ratio) split into evidence_bands bands
  // (the differences of successive fits, the smoothest fit the last band), each scaled by
  // max(0, 1 - n_j / e_j) (positive-part James-Stein), e_j = c_j' M c_j its energy in the data
  // term M and n_j the same band's energy when every residual is the floor f alone (the mean over
  // evidence_probes random-sign probes through the same solves). One band: the whole correction
  // scaled as one (the first version of this test). Without it a model that is already right
  // learns the examples' per-example errors (noise, depth steps, the locks' pose error): from our
  // own person's exact model, B ends 0.19 of itself off along the normals after 5 alternations.
  // On by default since the rests lock the poses: our own person tracks no worse than unrigged
  // (without it 0.015-0.023 RMSE worse), the facecap heads keep their goals (capture/face/
  // README.md, "Keeping corrections band by band").
  bool shrink_to_evidence = true;
  int evidence_probes = 8;
  int evidence_bands = 2;  // Measured best of 1, 2 and 4 on our own faces (and the cheapest).
  double evidence_band_ratio = 10.0;
  // The floor f (point-to-plane, metres); 0: per alternation, the floor_quantile of the neutral
  // examples' weighted RMS residuals (prompt all 0 on the lower face; b0 is personalize's, fitted
  // at the sensor's noise); no neutral example and 0: no evidence test.
  double floor_m = 0.0;
  // 0.5: the median (each rest is a neutral example, so an enrolment has ~28 of them, and their
  // largest is an extreme that grows with their number); 1: the largest (before session 8).
  double floor_quantile = 0.5;
  TrackerOptions lock;  // The pose lock per example (FaceTracker::LockPose).
  // Each example's rest (RiggingExample::rest_depth) also rigged as a neutral example of its own
  // (its pose locked on itself): b0 seen at rest in every wearing, as well as in the expressions.
  // Measured on the facecap heads (facial.csv): the neutral 0.055 / 0.051 -> 0.035 / 0.032,
  // correlation 0.866 / 0.861 -> 0.877 / 0.876 (capture/face/README.md).
  bool rests_as_neutral_examples = true;
  // How an example's rest (RiggingExample::rest_depth) sets its pose. Both 0 (the default: the
  // headset's camera, which sits on the head, so a rest and its hold share one pose): the pose is
  // locked on the rest and held there. Both > 0 (a camera the head moves in front of: enrol's,
  // outside the headset): the pose locked on the rest is where the example's own pose starts, and
  // it is refined on the expression with a Gaussian prior toward the rest's, of these sigmas: the
  // rotation (degrees) and the displacement of the face's centre (the centroid of the vertices
  // the rigging uses, mm): how far a head moves between a rest and its hold.
  double rest_prior_deg = 0.0;
  double rest_prior_mm = 0.0;
  // For measurement against known truth (tests): every example's camera_from_model held at this
  // (one per example), not locked nor refined; empty: locked and refined.
  std::vector<Eigen::Isometry3f> held_poses;
  // A camera that sees the whole face (enrolment's, outside the headset): the examples' upper face
  // moves too (brows, cheek squint, puff), which the lower-face weights cannot explain. True: the
  // model is also deformed by each prompt's upper-face weights, held at the prompt (not estimated,
  // not refined), so that motion is not learnt into b0 and the lower channels.
  bool hold_upper_at_prompt = false;
  // The channels rigged: their weights estimated per example (around the prompt) and their
  // expressions refined, in this order (kChannels indices, each once, at most kLowerChannelCount
  // of them); empty (the default): the 20 lower channels. The others are not refined: with
  // hold_upper_at_prompt they deform the model at each example's prompt (so a caller holds them at
  // given weights by prompting those), without it they are left out. ExampleRiggingResult's
  // per-channel figures are the rigged channels'. (enrol's second pass, live::RigUpperFace, rigs
  // the 8 upper channels and the lower ones but the 8 it holds at the first pass's weights.)
  std::vector<int> rigged_channels;
  // Called once per alternation after its weights step (0: against the model as given), with the
  // model as it then is and the examples' weights and poses: for measuring the refinement against
  // a known truth (tests); empty: not called.
  struct Alternation {
    int alternation = 0;
    double residual_m = 0.0;
    const FaceModel* model = nullptr;
    const std::vector<std::array<float, kChannelCount>>* weights = nullptr;
    const std::vector<Eigen::Isometry3d>* poses = nullptr;
  };
  std::function<void(const Alternation&)> on_alternation;
  bool IsValid(std::string* why) const;
};

struct ExampleRiggingResult {
  // RMS point-to-plane residual over every example (associated vertices), metres: [0] with the
  // transferred B (weights and poses fitted to it), then after each alternation.
  std::vector<double> residual_m;
  std::vector<ChannelWeights> weights;                   // Estimated per example.
  std::vector<Eigen::Isometry3f> poses;                  // camera_from_model per example.
  std::array<double, kChannelCount> correction_rms_m{};  // RMS of D_c over the free vertices.
  std::array<double, kChannelCount>
      magnitude_ratio{};                  // RMS |B_c + D_c| / RMS |B_c|, free vertices.
  double neutral_correction_rms_m = 0.0;  // RMS of b0's correction over the vertices seen.
  // shrink_to_evidence: the fraction of each channel's and of b0's correction kept in the last
  // alternation, and the floor it used (metres).
  std::array<double, kChannelCount> correction_kept{};
  double neutral_correction_kept = 1.0;
  double floor_m = 0.0;
  int free_vertices = 0;  // Vertices some channel's correction lives on.
};

// Refines `model`'s lower-face expressions in place from `examples` seen through `intrinsics`;
// `camera_from_model_guess` starts every example's pose lock (the headset's nominal pose, or the
// personalisation's). Errors: no example, a depth of the wrong size, no overlap of an example with
// the model. Progress (one line per alternation) goes to the log.
Result<ExampleRiggingResult> RigFromExamples(const CameraIntrinsics& intrinsics,
                                             const std::vector<RiggingExample>& examples,
                                             const Eigen::Isometry3f& camera_from_model_guess,
                                             const ExampleRiggingOptions& options,
                                             FaceModel* model);

// The examples folder (capture/face/README.md, "Enrolment examples"): a recorded sequence
// (sequence.h) plus DIR/prompts.csv, one row per example: first_frame,last_frame,name and
// b.<channel> for the prompted weights (any subset of the 28 names; missing = 0), and optionally
// rest_first,rest_last: the relaxed face before the hold in the same wearing (-1: none; the
// example's rest_depth). Each example is the per-pixel median of its frames. Errors name the
// file, line and field.
Result<std::vector<RiggingExample>> LoadRiggingExamples(const std::filesystem::path& dir,
                                                        CameraIntrinsics* intrinsics);
// One row of prompts.csv: the frames an example holds (inclusive) and what it was prompted.
struct PromptedFrames {
  int first_frame = 0;
  int last_frame = 0;
  ExamplePrompt prompt;
  int rest_first = -1;  // The rest before the hold (inclusive); -1: none.
  int rest_last = -1;
};
// prompts.csv (the format LoadRiggingExamples reads), written atomically.
Status SavePromptsCsv(const std::filesystem::path& path, const std::vector<PromptedFrames>& rows);
// prompts.csv of `prompts`, `frames_per_example` each, back to back from frame 0; with
// `with_rest`, each hold follows its rest of as many frames.
Status SavePromptsCsv(const std::filesystem::path& path, const std::vector<ExamplePrompt>& prompts,
                      int frames_per_example, bool with_rest = false);

}  // namespace facecast::capture::face
