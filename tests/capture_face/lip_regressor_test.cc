// The lip regressor's scale normalisation and its file versions (lip_regressor.h, LIPS.sdm in
// capture/face/README.md): a scale-normalised regressor finds the lips of a face shown smaller
// than any it was trained on about as well, relative to the mouth's size, while one in pixels does
// not; version-2 files (pixels) still load and predict, a newer version says which it is.
#include "facecast/capture/face/lip_regressor.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <string_view>

#include "face_test_util.h"
#include "facecast/shared/binary_io.h"
#include "facecast/shared/files.h"

namespace facecast::capture::face {
namespace {

// `samples` shown at `factor` of their size: the image resized, the landmarks with it (pixel
// centres at integer coordinates, as cv::resize maps them).
std::vector<LipTrainingSample> Scaled(const std::vector<LipTrainingSample>& samples, float factor) {
  std::vector<LipTrainingSample> out = samples;
  auto at = [&](const Eigen::Vector2f& p) {
    return Eigen::Vector2f((p.x() + 0.5f) * factor - 0.5f, (p.y() + 0.5f) * factor - 0.5f);
  };
  for (auto& s : out) {
    cv::resize(s.color, s.color, cv::Size(), factor, factor, cv::INTER_AREA);
    for (auto& p : s.truth) p = at(p);
    for (auto& p : s.start) p = at(p);
  }
  return out;
}

double MeanError(LipRegressor& reg, const std::vector<LipTrainingSample>& samples) {
  std::vector<Eigen::Vector2f> out;
  double sum = 0.0;
  for (const auto& s : samples) {
    reg.Predict(s.color, s.start, &out);
    sum += MeanLandmarkError(out, s.truth) / samples.size();
  }
  return sum;
}

TEST(LipRegressor, ScaleNormalisedDescentFollowsTheMouthsSize) {
  LipDataOptions train;
  train.images = 150;
  train.first_identity = 500;
  const auto samples = RenderLipTrainingSamples(Generic(), train);
  LipTrainingOptions normalised, pixels;
  pixels.normalise_scale = false;
  Result<std::unique_ptr<LipRegressor>> a = LipRegressor::Train(samples, normalised);
  Result<std::unique_ptr<LipRegressor>> b = LipRegressor::Train(samples, pixels);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT((*a)->reference_size_px(), 10.0f);
  EXPECT_EQ((*b)->reference_size_px(), 0.0f);
  LipDataOptions test = train;
  test.images = 30;
  test.first_identity = 700000;
  test.starts_per_image = 1;
  const auto held = RenderLipTrainingSamples(Generic(), test);
  const auto small = Scaled(held, 0.65f);  // The facecap heads' mouths are 0.64-0.81 of ours.
  double start = 0.0, small_start = 0.0;
  for (std::size_t i = 0; i < held.size(); ++i) {
    start += MeanLandmarkError(held[i].start, held[i].truth) / held.size();
    small_start += MeanLandmarkError(small[i].start, small[i].truth) / held.size();
  }
  const double a_full = MeanError(**a, held), a_small = MeanError(**a, small);
  const double b_full = MeanError(**b, held), b_small = MeanError(**b, small);
  std::printf(
      "start %.2f px (at 0.65x %.2f): scale-normalised %.2f -> at 0.65x %.2f px (%.2f of its "
      "size); in pixels %.2f -> %.2f px (%.2f)\n",
      start, small_start, a_full, a_small, a_small / a_full, b_full, b_small, b_small / b_full);
  // At full size both do about the same (they see the same patches there).
  EXPECT_LT(a_full, 0.7 * start);
  EXPECT_LT(b_full, 0.7 * start);
  // Shown at 0.65x the normalised one's error scales with the mouth (0.65x, up to the
  // resampling's blur: measured 0.76x); the one in pixels, seeing patches 1.5x too large and
  // stepping 1.5x too far, less so (0.82x; 2.69 against 2.38 px).
  EXPECT_LT(a_small, 0.85 * a_full);
  EXPECT_LT(a_small, 0.95 * b_small);
}

// The near cascade (LipStart::kTracked), trained on the near starts alone: from starts as a
// tracker gives them (about a pixel off) it makes them better, where the full cascade, whose
// coarse first stages are trained to make large steps, makes them worse; and adding it leaves
// the full cascade's steps as they were (it is trained after them, on the same samples).
TEST(LipRegressor, TheNearCascadeKeepsATrackedStartRight) {
  LipDataOptions train;
  train.images = 120;
  train.first_identity = 500;
  train.near_start_fraction = 0.5;
  train.vary_appearance = true;
  const auto samples = RenderLipTrainingSamples(Generic(), train);
  LipTrainingOptions full, both;
  full.first_patch_scale = both.first_patch_scale = 3.0;
  both.near_stages = 2;
  Result<std::unique_ptr<LipRegressor>> a = LipRegressor::Train(samples, full);
  Result<std::unique_ptr<LipRegressor>> b = LipRegressor::Train(samples, both);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ((*a)->near_stage_count(), 0);
  EXPECT_EQ((*b)->near_stage_count(), 2);
  LipDataOptions test = train;
  test.images = 40;
  test.first_identity = 700000;
  test.starts_per_image = 1;
  test.near_start_fraction = 1.0;
  const auto near = RenderLipTrainingSamples(Generic(), test);
  test.near_start_fraction = 0.0;
  const auto far = RenderLipTrainingSamples(Generic(), test);
  std::vector<Eigen::Vector2f> out, other;
  double start = 0.0, through_full = 0.0, through_near = 0.0;
  for (const auto& s : near) {
    start += MeanLandmarkError(s.start, s.truth) / near.size();
    (*b)->Predict(s.color, s.start, &out, LipStart::kUnknown);
    through_full += MeanLandmarkError(out, s.truth) / near.size();
    (*b)->Predict(s.color, s.start, &out, LipStart::kTracked);
    through_near += MeanLandmarkError(out, s.truth) / near.size();
  }
  std::printf("near starts %.2f px: full cascade %.2f px, near cascade %.2f px\n", start,
              through_full, through_near);
  EXPECT_GT(through_full, start);  // What the near cascade is for.
  EXPECT_LT(through_near, 0.95 * start);
  for (const auto& s : far) {
    (*a)->Predict(s.color, s.start, &out);
    (*b)->Predict(s.color, s.start, &other);
    ASSERT_EQ(out, other);
  }
  LipTrainingOptions none = both;
  std::vector<LipTrainingSample> no_near = samples;
  for (auto& s : no_near) s.near_start = false;
  Result<std::unique_ptr<LipRegressor>> c = LipRegressor::Train(no_near, none);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("near-start"), std::string::npos) << c.message();
}

// A small regressor file of `version` (2 landmarks, 1 cell of 1 px, 1 bin, 1 stage; R = 0, so
// the step is the offset): version 2 is in pixels with a verifier, version 3 adds the reference
// size (4 px) and per-stage patch scales, version 4 a near cascade (one stage, its step the other
// way, no verifier of its own) and no edge verifier.
std::string TinyFile(std::uint32_t version) {
  BinaryWriter w(BinaryFormat{std::string_view("FCLIPS\0\0", 8), version, ".sdm lip regressor"});
  for (std::uint32_t v : {2u, 1u, 1u, 1u, 1u}) w.Pod(v);  // L, cells, cell_px, bins, stages.
  if (version >= 3) w.Pod(4.0f);                          // Reference size.
  if (version >= 3) w.Pod(1.0f);                          // Stage 1's patch scale.
  for (int i = 0; i < 8; ++i) w.Pod(0.0f);                // R (4 x 2).
  for (float f : {1.5f, -2.0f, 1.5f, -2.0f}) w.Pod(f);    // Offset: the step.
  if (version >= 4) {
    w.Pod(1u);    // Near stages.
    w.Pod(1.0f);  // Its patch scale.
    for (int i = 0; i < 8; ++i) w.Pod(0.0f);
    for (float f : {-1.0f, 0.5f, -1.0f, 0.5f}) w.Pod(f);
    w.Pod(0u);  // No near verifier: the full cascade's.
  }
  w.Pod(3u);                                    // Verifier size D + 1.
  for (float f : {0.0f, 0.0f, 2.0f}) w.Pod(f);  // Predicted error 2 px.
  w.Pod(3.0f);
  w.Pod(9.0f);
  if (version >= 4) {
    w.Pod(0u);    // No edge verifier.
    w.Pod(0.0f);  // hidden_px.
    w.Pod(0.0f);  // near hidden_px.
  }
  return std::move(w).Finish();
}

// VerifierError probes the verifier at any shape (lip_confidence_sweep's peaked-response
// candidate): at Predict's result, sized by its start, it is Predict's own prediction, through the
// verifier of the cascade asked for (the committed file has one per cascade), and moving the shape
// off the lips raises it.
TEST(LipRegressor, TheVerifierProbedAtTheResultIsPredictsOwn) {
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Load(
      std::filesystem::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm");
  ASSERT_TRUE(reg.ok()) << reg.message();
  ASSERT_GT((*reg)->near_stage_count(), 0);
  LipDataOptions o;
  o.images = 12;
  o.first_identity = 930000;
  o.starts_per_image = 1;
  o.near_start_fraction = 0.5;
  std::vector<Eigen::Vector2f> out, moved;
  double here = 0.0, off = 0.0;
  int differ = 0;
  for (const auto& s : RenderLipTrainingSamples(Generic(), o)) {
    for (LipStart from : {LipStart::kUnknown, LipStart::kTracked}) {
      (*reg)->Predict(s.color, s.start, &out, from);
      const float predicted = (*reg)->predicted_error_px();
      EXPECT_FLOAT_EQ((*reg)->VerifierError(s.color, out, from, &s.start), predicted);
      const LipStart other = from == LipStart::kTracked ? LipStart::kUnknown : LipStart::kTracked;
      differ += (*reg)->VerifierError(s.color, out, other, &s.start) != predicted ? 1 : 0;
      EXPECT_EQ((*reg)->predicted_error_px(), predicted) << "VerifierError left it alone";
      moved = out;
      for (auto& p : moved) p.y() += 0.5f * LipRegressor::ShapeSize(out);
      here += predicted;
      off += (*reg)->VerifierError(s.color, moved, from, &s.start);
    }
  }
  EXPECT_EQ(differ, 24) << "each cascade has a verifier of its own";
  EXPECT_GT(off, here + 24 * 2.0) << "half a mouth off the lips predicts over 2 px more";
}

// HeldOffsetPx against a known held offset under noise: every landmark 1 px off in its own
// direction plus 5 px of noise per coordinate over 40 samples (as on the real heads' far starts),
// and no offset at all. The plain length of each landmark's mean, what train-lips' bias was
// until session 8, reads the noise as offset.
TEST(LipRegressor, TheHeldOffsetIsMeasuredWithoutTheNoise) {
  std::mt19937_64 rng(7);
  std::normal_distribution<float> noise(0.0f, 5.0f);
  std::uniform_real_distribution<float> angle(0.0f, 6.2831853f);
  for (float held : {1.0f, 0.0f}) {
    double estimate = 0.0, plain = 0.0;
    const int trials = 20, samples = 40, landmarks = 18;
    for (int t = 0; t < trials; ++t) {
      std::vector<Eigen::Vector2f> offset(landmarks);
      for (auto& o : offset) {
        const float a = angle(rng);
        o = held * Eigen::Vector2f(std::cos(a), std::sin(a));
      }
      std::vector<std::vector<Eigen::Vector2f>> residuals(samples);
      std::vector<Eigen::Vector2f> mean(landmarks, Eigen::Vector2f::Zero());
      for (auto& r : residuals) {
        for (int k = 0; k < landmarks; ++k) {
          r.push_back(offset[k] + Eigen::Vector2f(noise(rng), noise(rng)));
          mean[k] += r.back() / samples;
        }
      }
      estimate += HeldOffsetPx(residuals) / trials;
      for (const auto& m : mean) plain += m.norm() / (landmarks * trials);
    }
    std::printf("held %.1f px: HeldOffsetPx %.2f px, the means' length %.2f px\n", held, estimate,
                plain);
    // Measured 0.97 / 0.25 px against the means' 1.33 / 0.96 (with none held, the noise's
    // positive part is what is left of it).
    EXPECT_NEAR(estimate, held, 0.3);
    EXPECT_GT(plain - held, 2.0 * std::abs(estimate - held))
        << "the plain mean's length counts the noise";
  }
  EXPECT_EQ(HeldOffsetPx({}), 0.0);
  EXPECT_EQ(HeldOffsetPx({{Eigen::Vector2f(3, 4)}}), 0.0) << "one sample: no second half";
  EXPECT_NEAR(HeldOffsetPx({{Eigen::Vector2f(3, 4)}, {Eigen::Vector2f(3, 4)}}), 5.0, 1e-6);
}

TEST(LipRegressor, OlderFilesLoadAndNewerOnesSayWhich) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("facecast_lips_versions_" + std::to_string(::getpid()) + ".sdm");
  const cv::Mat image(20, 20, CV_8UC3, cv::Scalar::all(100));
  std::vector<Eigen::Vector2f> out;
  // Version 2: in pixels, the step as stored; version 3: in units of the start's size (2 px: the
  // landmarks 4 px apart) over the reference (4 px), half the step.
  const std::vector<Eigen::Vector2f> start = {{10.0f, 10.0f}, {14.0f, 10.0f}};
  for (std::uint32_t version : {2u, 3u, 4u}) {
    ASSERT_TRUE(WriteFileAtomically(path, TinyFile(version)).ok());
    Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Load(path);
    ASSERT_TRUE(reg.ok()) << reg.message();
    EXPECT_EQ((*reg)->reference_size_px(), version == 2 ? 0.0f : 4.0f);
    EXPECT_EQ((*reg)->near_stage_count(), version == 4 ? 1 : 0);
    const float confidence = (*reg)->Predict(image, start, &out);
    EXPECT_FLOAT_EQ(confidence, 1.0f);  // Predicted 2 px <= good_px 3.
    const Eigen::Vector2f expected =
        version == 2 ? Eigen::Vector2f(11.5f, 8.0f) : Eigen::Vector2f(10.75f, 9.0f);
    EXPECT_FLOAT_EQ(out[0].x(), expected.x()) << "version " << version;
    EXPECT_FLOAT_EQ(out[0].y(), expected.y()) << "version " << version;
    // A tracked start takes the near cascade where there is one (its step: (-1, 0.5) x 0.5),
    // the full one otherwise.
    (*reg)->Predict(image, start, &out, LipStart::kTracked);
    const Eigen::Vector2f tracked = version == 4 ? Eigen::Vector2f(9.5f, 10.25f) : expected;
    EXPECT_FLOAT_EQ(out[0].x(), tracked.x()) << "version " << version;
    EXPECT_FLOAT_EQ(out[0].y(), tracked.y()) << "version " << version;
    // Saved again, it is the newest version and predicts the same.
    if (version == 4) {
      ASSERT_TRUE((*reg)->Save(path).ok());
      Result<std::string> bytes = ReadFile(path);
      ASSERT_TRUE(bytes.ok());
      EXPECT_EQ(*bytes, TinyFile(4));
    }
  }
  ASSERT_TRUE(WriteFileAtomically(path, TinyFile(5)).ok());
  Result<std::unique_ptr<LipRegressor>> newer = LipRegressor::Load(path);
  ASSERT_FALSE(newer.ok());
  EXPECT_NE(newer.message().find("version 5"), std::string::npos) << newer.message();
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace facecast::capture::face
