// Example-based facial rigging (example_rigging.h; issue 9 point 2): the personal model's
// expressions refined from prompted enrolment examples that are performed imprecisely.
//  - The prompts and the simulated imprecise performance.
//  - Our own generated person (known synthetic truth, its expressions the generic ones
//    transferred), personalised through the headset as a user would be: the examples' weights are
//    recovered better than the prompts give them, and what tracking a held-out performance does.
//  - Real ARKit heads (../shared/assets-ref facecap; skipping without it): the enrolment simulated
//    by rendering the rig's own targets at the prompts, then the Live Link `facial.csv` in another
//    wearing tracked with the refined model, against the transferred-only model and the true rig.
//    (example_rigging_rom_test.cc: the 134 s range-of-motion take, labelled slow.)
#include "facecast/capture/face/example_rigging.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "example_rigging_measure.h"
#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"

namespace facecast::capture::face::rigging_test {
namespace {

TEST(ExampleRigging, PromptsCoverEveryLowerChannelAndPerformancesAreBoundedAndImprecise) {
  std::array<bool, kChannelCount> covered{};
  for (const ExamplePrompt& p : LowerFacePrompts()) {
    for (int c = 0; c < kChannelCount; ++c) {
      EXPECT_TRUE(p.weights[c] >= 0.0f && p.weights[c] <= 1.0f);
      if (c < kFirstLowerChannel) {
        EXPECT_EQ(p.weights[c], 0.0f) << p.name;
      }
      covered[c] = covered[c] || p.weights[c] > 0.0f;
    }
  }
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) EXPECT_TRUE(covered[c]) << c;
  EXPECT_EQ(LowerFacePrompts().front().name, "neutral");
  std::mt19937_64 rng(3);
  double min_ratio = 1.0, max_ratio = 0.0, bleed = 0.0;
  for (int rep = 0; rep < 20; ++rep) {
    for (const ExamplePrompt& p : LowerFacePrompts()) {
      const Weights w = PerformPrompt(p, rng);
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
        ASSERT_TRUE(w[c] >= 0.0f && w[c] <= 1.0f);
        if (p.weights[c] > 0.0f) {
          min_ratio = std::min<double>(min_ratio, w[c] / p.weights[c]);
          max_ratio = std::max<double>(max_ratio, w[c] / p.weights[c]);
        } else {
          bleed = std::max<double>(bleed, w[c]);
        }
      }
    }
  }
  // Under-performed (0.6-1.0 of the prompt, plus whatever bleeds in from a partner), never more
  // than a little bleed elsewhere.
  EXPECT_GE(min_ratio, 0.6);
  EXPECT_LT(min_ratio, 0.65);
  EXPECT_LE(max_ratio, 1.0 + 0.12 * 2 + 1e-6);
  EXPECT_GT(bleed, 0.05);
  EXPECT_LE(bleed, 0.24 + 1e-6);
}

TEST(ExampleRigging, RefusesBadInput) {
  FaceModel model = MakeAvatar(Generic(), 3, /*transfer_expressions=*/true);
  CameraIntrinsics k;
  const Eigen::Isometry3f guess = NominalCameraFromModel(model);
  Result<ExampleRiggingResult> none = RigFromExamples(k, {}, guess, {}, &model);
  EXPECT_FALSE(none.ok());
  RiggingExample small;
  small.name = "tiny";
  small.depth = cv::Mat(10, 10, CV_16UC1, cv::Scalar(150));
  Result<ExampleRiggingResult> wrong = RigFromExamples(k, {small}, guess, {}, &model);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.message().find("tiny"), std::string::npos) << wrong.message();
  EXPECT_NE(wrong.message().find("320x240"), std::string::npos) << wrong.message();
  RiggingExample rest = small;
  rest.depth = cv::Mat(k.height, k.width, CV_16UC1, cv::Scalar(0));
  rest.rest_depth = small.depth;
  Result<ExampleRiggingResult> wrong_rest = RigFromExamples(k, {rest}, guess, {}, &model);
  ASSERT_FALSE(wrong_rest.ok());
  EXPECT_NE(wrong_rest.message().find("rest depth"), std::string::npos) << wrong_rest.message();
  ExampleRiggingOptions bad;
  bad.smoothness = 0.0;
  RiggingExample blank = small;
  blank.depth = cv::Mat(k.height, k.width, CV_16UC1, cv::Scalar(0));
  EXPECT_FALSE(RigFromExamples(k, {blank}, guess, bad, &model).ok());
  // The rest prior: both sigmas or neither; the channels rigged: at most 20, each once, in range.
  auto refused = [&](const ExampleRiggingOptions& o, const char* what) {
    Result<ExampleRiggingResult> r = RigFromExamples(k, {blank}, guess, o, &model);
    ASSERT_FALSE(r.ok()) << what;
    EXPECT_NE(r.message().find(what), std::string::npos) << r.message();
  };
  ExampleRiggingOptions one_sigma;
  one_sigma.rest_prior_deg = 1.0;
  refused(one_sigma, "rest_prior_deg and rest_prior_mm");
  ExampleRiggingOptions too_many;
  for (int c = 0; c < kLowerChannelCount + 1; ++c) too_many.rigged_channels.push_back(c);
  refused(too_many, "rigged_channels: at most 20");
  ExampleRiggingOptions twice;
  twice.rigged_channels = {kFirstLowerChannel, kFirstLowerChannel};
  refused(twice, "rigged_channels: each a channel index");
  ExampleRiggingOptions outside;
  outside.rigged_channels = {kChannelCount};
  refused(outside, "rigged_channels: each a channel index");
  // A depth with nothing of the face in it.
  Result<ExampleRiggingResult> empty = RigFromExamples(k, {blank}, guess, {}, &model);
  EXPECT_FALSE(empty.ok());
}

// The scale step on known truth: the person's own model with every lower expression at 0.75 of
// its size, the examples performed exactly as prompted through a clean camera at the nominal pose
// and their weights held at the prompts (the truth; otherwise x B = (x / s)(s B) leaves the scale
// to the weights' prior). The data then say B is 1/0.75 = 1.33x as large. Measured: in 5
// alternations the scale step grows B to 1.08 (jawOpen), 1.17 (smile), 1.20 (funnel), without it
// 1.01-1.07 (the projective point-to-plane association sees only part of a misfit per alternation,
// and the regulariser holds the rest): it helps, it does not finish the job. Bounds with a margin.
TEST(ExampleRigging, TheScaleStepGrowsAShrunkModelTowardTheTruth) {
  constexpr float kShrink = 0.75f;
  const FaceModel person = MakeAvatar(Generic(), 5001, /*transfer_expressions=*/true);
  FaceModel shrunk = person;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
    for (Eigen::Vector3f& d : shrunk.expressions[c]) d *= kShrink;
  SyntheticCamera camera(person, Clean());
  std::vector<RiggingExample> examples;
  for (const ExamplePrompt& prompt : LowerFacePrompts()) {
    RgbdFrame frame;
    camera.Render(prompt.weights, Eigen::Isometry3f::Identity(), 0.0, &frame);
    RiggingExample e;
    e.name = prompt.name;
    e.prompt = prompt.weights;
    e.depth = frame.depth;
    examples.push_back(std::move(e));
  }
  ExampleRiggingOptions options;
  options.iterations = 5;
  options.prompted_alternations = options.iterations + 1;
  options.neutral_from_neutral_examples = true;
  auto refine = [&](bool free_scale, ExampleRiggingResult* out) {
    FaceModel model = shrunk;
    ExampleRiggingOptions o = options;
    o.free_scale = free_scale;
    Result<ExampleRiggingResult> r =
        RigFromExamples(camera.intrinsics(), examples, camera.CameraFromModel(), o, &model);
    EXPECT_TRUE(r.ok()) << r.message();
    if (r.ok()) *out = *r;
    return model;
  };
  ExampleRiggingResult with, without;
  const FaceModel scaled = refine(true, &with);
  refine(false, &without);
  const int jaw = *ChannelIndex("jawOpen"), smile = *ChannelIndex("mouthSmileLeft"),
            funnel = *ChannelIndex("mouthFunnel");
  for (int c : {jaw, smile, funnel}) {
    std::printf("%s: refined / shrunk magnitude %.2f with the scale step, %.2f without\n",
                std::string(kChannels[c].name).c_str(), with.magnitude_ratio[c],
                without.magnitude_ratio[c]);
    EXPECT_GT(with.magnitude_ratio[c], 1.05) << kChannels[c].name;
    EXPECT_LT(with.magnitude_ratio[c], 1.0 / kShrink + 0.05) << kChannels[c].name;
    EXPECT_GT(with.magnitude_ratio[c], without.magnitude_ratio[c] + 0.04) << kChannels[c].name;
  }
  EXPECT_LT(with.residual_m.back(), without.residual_m.back());
  // The jaw's own displacement back at the person's, vertex by vertex where it moves.
  double err = 0.0, ref = 0.0;
  for (std::size_t v = 0; v < person.expressions[jaw].size(); ++v) {
    if (person.expressions[jaw][v].norm() < 1e-3f) continue;
    err += (scaled.expressions[jaw][v] - person.expressions[jaw][v]).squaredNorm();
    ref += person.expressions[jaw][v].squaredNorm();
  }
  std::printf("jawOpen's relative error: %.3f (shrunk: %.3f)\n", std::sqrt(err / ref), 1 - kShrink);
  EXPECT_LT(std::sqrt(err / ref), 0.9 * (1.0 - kShrink));  // Measured 0.191 of 0.25.
}

// Our own generated person (avatar 5001, its expressions the generic ones transferred: the truth is
// in the model's span), personalised from 10 neutral frames through the headset as a user is (b0's
// lip line to the regressor's lips, as `personalize` does), then refined from the simulated
// enrolment; a random performance in another wearing tracked with both.
TEST(ExampleRigging, OwnPersonPersonalisedThroughTheHeadset) {
  Result<OwnPersonEnrolment> own =
      PersonaliseAndEnrolOwnPerson(5002, /*noise_free=*/false, /*lip_line=*/true);
  ASSERT_TRUE(own.ok()) << own.message();
  const FaceModel& person = own->person;
  const PersonalizeResult* personal = &own->personal;
  const std::vector<RiggingExample>& examples = own->examples;
  const std::vector<Weights>& performed = own->performed;
  const CameraIntrinsics& k = own->k;
  PersonalFace refined = personal->face;
  const ExampleRiggingOptions options;
  Result<ExampleRiggingResult> rig =
      RigFromExamples(k, examples, refined.camera_from_model, options, &refined.model);
  ASSERT_TRUE(rig.ok()) << rig.message();
  ASSERT_EQ(rig->residual_m.size(), static_cast<std::size_t>(options.iterations + 1));
  EXPECT_LT(rig->residual_m.back(), rig->residual_m.front());

  double weight_error = 0.0, prompt_error = 0.0;
  for (std::size_t e = 0; e < examples.size(); ++e) {
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      weight_error += std::pow(rig->weights[e][c] - performed[e][c], 2);
      prompt_error += std::pow(examples[e].prompt[c] - performed[e][c], 2);
    }
  }
  weight_error = std::sqrt(weight_error / (examples.size() * kLowerChannelCount));
  prompt_error = std::sqrt(prompt_error / (examples.size() * kLowerChannelCount));

  const auto [before, after, exact] = ScoreOwnPerson(person, personal->face, refined);
  std::printf(
      "own person 5001: examples' residual %.3f -> %.3f mm; their weights RMSE %.3f (the prompts: "
      "%.3f); random performance (300 frames) RMSE / correlation: transferred %.4f / %.3f, "
      "refined %.4f / %.3f, the true model %.4f / %.3f\n",
      1000 * rig->residual_m.front(), 1000 * rig->residual_m.back(), weight_error, prompt_error,
      before.rmse, before.correlation, after.rmse, after.correlation, exact.rmse,
      exact.correlation);
  EXPECT_LT(weight_error, prompt_error);
  double kept = 0.0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
    kept += rig->correction_kept[c] / kLowerChannelCount;
  std::printf(
      "evidence test: floor %.3f mm, channels' corrections kept %.2f on average, b0's %.2f\n",
      1000 * rig->floor_m, kept, rig->neutral_correction_kept);
  EXPECT_GT(rig->floor_m, 0.0);
  EXPECT_LT(kept, 0.6);  // Little of what the floor alone would give is kept (measured 0.25).
  // On our own faces the transferred expressions are (nearly) the truth, so all the refinement can
  // learn is each example's own error (its noise, depth steps and pose). The evidence test (on by
  // default, the floor the neutral examples' median) keeps little of that: measured RMSE 0.1092 ->
  // 0.1115, correlation 0.917 -> 0.911 with b0's lip line from the lips (depth alone: 0.1113 ->
  // 0.1109, 0.915 -> 0.917; the true model 0.1084 / 0.919; with every correction kept whole, the
  // default before, 0.1312 / 0.876). The margin is the spread of one enrolment: over
  // enrolments 5002 / 5012 / 5022 the rigged minus unrigged difference reads -0.0004, +0.0013,
  // +0.0044 RMSE (sd 0.0024) and +0.002, +0.004, -0.009 correlation (sd 0.007); two sd of each
  // are allowed (the corrections kept whole read +0.0199 / -0.039 here, +0.0226 and +0.0154 at
  // the other two: 8 sd worse).
  EXPECT_LT(after.rmse, before.rmse + 0.005);
  EXPECT_GT(after.correlation, before.correlation - 0.014);
}

void CheckFacial(const char* file, std::uint64_t seed) {
  if (!HaveAssets(file, "facial.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  // Personalised as `personalize` does: b0's lip line where the regressor finds the lips.
  const HeadFigures fig = MeasureHead(file, seed, "facial.csv", 30.0, 300, {}, /*lip_line=*/true);
  ASSERT_TRUE(fig.ok);
  const Score& transferred = fig.model[0];
  const Score& refined = fig.model[1];
  EXPECT_LT(fig.residual_after, 0.75 * fig.residual_before);
  // Each example's pose locked on its rest, and every rest a neutral example too
  // (RiggingExample::rest_depth; before, the pose was locked and refined on the expression itself,
  // 0.9-1.3 mm off: example_rigging_oracle_test), the evidence test on (the default since session
  // 8) and the head frame's origin the mouth's corners in the mesh (head_frame.h; it moves these
  // renders' camera, so the figures are in effect another wearing) and b0's lip line refined to the
  // regressor's lips (PersonalizeOptions::lips, the default of `personalize`). Measured (plain /
  // mit): RMSE 0.0440 / 0.0531 (goal 0.08), mean correlation 0.899 / 0.914 over the 11 channels
  // that move (0.911 / 0.914 over the 9 with sd > 0.02; the true rig 0.902 / 0.927), neutral 0.026
  // / 0.016. b0 refined to depth alone (merged main before): 0.0486 / 0.0476, 0.862 / 0.895 (0.908
  // / 0.910), neutral 0.030 / 0.033. Before the origin moved: with the evidence test 0.858 / 0.880
  // (wearings 25 / 35: 0.885 / 0.885), every correction kept whole 0.875 / 0.876. The issue's
  // goals, asserted (before the rests: correlation 0.707 / 0.806, bound 0.58;
  // capture/face/README.md, "Where the correlation goes", "Keeping corrections band by band").
  EXPECT_LE(refined.score.rmse, 0.08);
  EXPECT_LT(refined.score.rmse, 0.6 * transferred.score.rmse);
  EXPECT_LE(refined.neutral_max, 0.05);
  EXPECT_GT(refined.score.correlation, transferred.score.correlation + 0.3);
  EXPECT_GE(refined.score.correlation, 0.85);
  EXPECT_GT(refined.score_02.correlation, 0.88);
  EXPECT_GE(refined.score.moving, 10);
}

TEST(ExampleRiggingRealHead, FacecapPlainFacial) { CheckFacial("facecap_plain.glb", 5); }
TEST(ExampleRiggingRealHead, FacecapGenericMitFacial) {
  CheckFacial("facecap_head_generic_mit.glb", 15);
}

}  // namespace
}  // namespace facecast::capture::face::rigging_test
