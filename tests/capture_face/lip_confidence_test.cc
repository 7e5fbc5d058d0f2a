// The lip regressor's confidence (lip_regressor.h): trained on varied appearance with occluded
// lips and far-off starts, it says "found" on held-out faces it has not seen and "not found" when
// the lips are hidden; Predict stays allocation-free and the confidence survives Save/Load; the
// tracker flags a frame fitted without lips kLipsNotFound, and a sequence whose lips a hand hides
// or whose light goes out keeps tracking on depth alone. Also the training renders' appearance
// (synthetic camera options, determinism, spread) and the ROC AUC the evaluation reports.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <random>

#include "counting_allocator.h"
#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"

namespace facecast::capture::face {
namespace {

struct Figures {
  double start_px = 0.0, error_px = 0.0, confidence = 0.0, found = 0.0;
};

Figures Evaluate(LipRegressor& reg, const std::vector<LipTrainingSample>& held) {
  Figures f;
  std::vector<Eigen::Vector2f> out;
  for (const auto& s : held) {
    const float c = reg.Predict(s.color, s.start, &out);
    f.start_px += MeanLandmarkError(s.start, s.truth) / held.size();
    f.error_px += MeanLandmarkError(out, s.truth) / held.size();
    f.confidence += c / held.size();
    f.found += (c >= kMinLipConfidence ? 1.0 : 0.0) / held.size();
  }
  return f;
}

TEST(LipConfidence, FindsUnseenFacesAndNotHiddenLips) {
  LipDataOptions train;
  train.images = 220;
  train.vary_appearance = true;
  train.occluded_fraction = 0.2;
  train.far_start_fraction = 0.15;
  const auto samples = RenderLipTrainingSamples(Generic(), train);
  int hidden = 0;
  for (const auto& s : samples) hidden += s.lips_hidden ? 1 : 0;
  EXPECT_GT(hidden, 60);  // About 20 % of 660 samples.
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Train(samples, LipTrainingOptions{});
  ASSERT_TRUE(reg.ok()) << reg.message();
  ASSERT_TRUE((*reg)->has_verifier());

  LipDataOptions test;
  test.images = 60;
  test.first_identity = 777000;  // People, lighting and noise not in training.
  test.starts_per_image = 1;
  test.vary_appearance = true;
  const auto visible = RenderLipTrainingSamples(Generic(), test);
  test.occluded_fraction = 1.0;
  const auto occluded = RenderLipTrainingSamples(Generic(), test);
  const Figures v = Evaluate(**reg, visible), o = Evaluate(**reg, occluded);
  std::printf(
      "visible: %.2f -> %.2f px, confidence %.2f, found %.0f %%; occluded: confidence %.2f, "
      "found %.0f %%\n",
      v.start_px, v.error_px, v.confidence, 100 * v.found, o.confidence, 100 * o.found);
  // The generator's lip expressions are ARKit-sized, so the lips move further
  // than they did: the bound is relative to how far the start shape is off. The varied
  // appearance spans the Fitzpatrick range, lips without contrast, textures and any light, which
  // a small training set covers less well (measured 4.92 of 7.05 px; 220 images).
  EXPECT_LT(v.error_px, 0.75 * v.start_px);
  EXPECT_LT(v.error_px, 5.5);
  EXPECT_GT(v.found, 0.75);
  EXPECT_LT(o.found, 0.1);
  EXPECT_GT(v.confidence, o.confidence + 0.4);

  // Save / Load keeps the verifier; Predict allocates nothing.
  const auto path = std::filesystem::temp_directory_path() /
                    ("facecast_lips_" + std::to_string(::getpid()) + ".sdm");
  ASSERT_TRUE((*reg)->Save(path).ok());
  Result<std::unique_ptr<LipRegressor>> back = LipRegressor::Load(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(back.ok()) << back.message();
  std::vector<Eigen::Vector2f> a, b;
  const float ca = (*reg)->Predict(visible[0].color, visible[0].start, &a);
  const float cb = (*back)->Predict(visible[0].color, visible[0].start, &b);
  EXPECT_EQ(ca, cb);
  EXPECT_EQ(a, b);
  const long before = facecast::testing::AllocationCount();
  for (int i = 0; i < 5; ++i) (*back)->Predict(visible[i].color, visible[i].start, &b);
  EXPECT_EQ(facecast::testing::AllocationCount() - before, 0);
}

// The version-4 parts (the near cascade and the edge verifier) survive Save/Load, and Predict
// allocates nothing through either cascade with either verifier. The edge verifier leaves the
// descriptor verifier the veto: hidden lips still read as not found.
TEST(LipConfidence, NearCascadeAndEdgeVerifierSaveLoadAndAllocateNothing) {
  LipDataOptions train;
  train.images = 100;
  train.first_identity = 3100;
  train.near_start_fraction = 0.5;
  train.occluded_fraction = 0.2;
  const auto samples = RenderLipTrainingSamples(Generic(), train);
  LipTrainingOptions options;
  options.near_stages = 2;
  options.near_verifier = true;
  options.edge_verifier = true;
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Train(samples, options);
  ASSERT_TRUE(reg.ok()) << reg.message();
  ASSERT_TRUE((*reg)->has_edge_verifier());
  const auto path = std::filesystem::temp_directory_path() /
                    ("facecast_lips_v4_" + std::to_string(::getpid()) + ".sdm");
  ASSERT_TRUE((*reg)->Save(path).ok());
  Result<std::unique_ptr<LipRegressor>> back = LipRegressor::Load(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ((*back)->near_stage_count(), 2);
  LipDataOptions test = train;
  test.images = 20;
  test.first_identity = 778000;
  test.starts_per_image = 1;
  test.occluded_fraction = 0.0;
  const auto visible = RenderLipTrainingSamples(Generic(), test);
  test.occluded_fraction = 1.0;
  const auto hidden = RenderLipTrainingSamples(Generic(), test);
  std::vector<Eigen::Vector2f> a, b;
  for (const LipStart from : {LipStart::kUnknown, LipStart::kTracked}) {
    const float ca = (*reg)->Predict(visible[0].color, visible[0].start, &a, from);
    const float cb = (*back)->Predict(visible[0].color, visible[0].start, &b, from);
    EXPECT_EQ(ca, cb);
    EXPECT_EQ(a, b);
    const long before = facecast::testing::AllocationCount();
    for (int i = 0; i < 5; ++i) (*back)->Predict(visible[i].color, visible[i].start, &b, from);
    EXPECT_EQ(facecast::testing::AllocationCount() - before, 0);
  }
  int visible_found = 0, hidden_found = 0;
  for (const auto& s : visible)
    visible_found += (*back)->Predict(s.color, s.start, &b) >= kMinLipConfidence ? 1 : 0;
  for (const auto& s : hidden)
    hidden_found += (*back)->Predict(s.color, s.start, &b) >= kMinLipConfidence ? 1 : 0;
  std::printf("edge verifier: visible found %d of 20, hidden found %d of 20\n", visible_found,
              hidden_found);
  EXPECT_GE(visible_found, 14);
  EXPECT_LE(hidden_found, 2);
}

TEST(LipConfidence, TheCommittedRegressorSaysWhenTheLipsAreHidden) {
  const std::filesystem::path sdm =
      std::filesystem::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Load(sdm);
  ASSERT_TRUE(reg.ok()) << reg.message();
  ASSERT_TRUE((*reg)->has_verifier()) << sdm << " has no confidence: retrain it (README)";
  LipDataOptions test;
  test.images = 40;
  test.first_identity = 555000;
  test.starts_per_image = 1;
  test.vary_appearance = true;
  const Figures v = Evaluate(**reg, RenderLipTrainingSamples(Generic(), test));
  test.occluded_fraction = 1.0;
  const Figures o = Evaluate(**reg, RenderLipTrainingSamples(Generic(), test));
  std::printf("committed: visible %.2f px, found %.0f %%; occluded found %.0f %%\n", v.error_px,
              100 * v.found, 100 * o.found);
  // Measured 4.44 px, found 90 % (the regressor trained on the narrower appearance before it
  // read 5.16 px, found 73 % on these renders).
  EXPECT_GT(v.found, 0.82);
  EXPECT_LT(o.found, 0.1);
  EXPECT_LT(v.error_px, 5.0);
}

TEST(LipConfidence, TrackerFlagsAFrameWithoutLips) {
  const FaceModel avatar = MakeAvatar(Generic(), 3);
  SyntheticCamera camera(avatar, SyntheticCameraOptions{});
  auto tracker = FaceTracker::Create(avatar, camera.intrinsics(), NominalCameraFromModel(avatar),
                                     TrackerOptions{});
  ASSERT_TRUE(tracker.ok()) << tracker.message();
  RgbdFrame frame;
  camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &frame);
  (*tracker)->LockPose(frame);
  TrackResult r;
  (*tracker)->Track(frame, &camera.landmarks(), &r);
  EXPECT_EQ(r.flags & kLipsNotFound, 0);
  EXPECT_GT(r.landmark_rms_px, 0.0);
  (*tracker)->Track(frame, nullptr, &r);
  EXPECT_NE(r.flags & kLipsNotFound, 0);
  EXPECT_EQ(r.landmark_rms_px, 0.0);
  EXPECT_GT(r.confidence, 0.0);  // Depth alone still tracks.
}

// The rank formula against counting every pair (ties a half), and two known values.
TEST(LipEvaluation, RocAucCountsOrderedPairs) {
  EXPECT_DOUBLE_EQ(RocAuc({3, 4}, {1, 2}), 1.0);
  EXPECT_DOUBLE_EQ(RocAuc({1}, {1}), 0.5);
  EXPECT_DOUBLE_EQ(RocAuc({1, 2}, {3, 4}), 0.0);
  EXPECT_TRUE(std::isnan(RocAuc({}, {1})));
  std::mt19937_64 rng(5);
  std::uniform_int_distribution<int> level(0, 9);  // Coarse scores: many ties.
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<double> pos(37 + trial), neg(23 + 3 * trial);
    for (double& p : pos) p = level(rng) + 1.5 * (trial % 2);
    for (double& n : neg) n = level(rng);
    double pairs = 0.0;
    for (double p : pos) {
      for (double n : neg) pairs += p > n ? 1.0 : (p == n ? 0.5 : 0.0);
    }
    EXPECT_NEAR(RocAuc(pos, neg), pairs / (pos.size() * neg.size()), 1e-12);
  }
}

// The appearance options of the synthetic camera do what they say, on one noise-free render.
TEST(LipAppearance, CameraGainSaturationBlurAndHighlights) {
  const FaceModel avatar = MakeAvatar(Generic(), 3);
  auto render = [&](const SyntheticCameraOptions& o) {
    SyntheticCamera camera(avatar, o);
    RgbdFrame frame;
    camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &frame);
    return frame.color;
  };
  const SyntheticCameraOptions base = Clean();
  const cv::Mat plain = render(base);
  SyntheticCameraOptions o = base;
  o.gain = 0.5;  // Half the linear radiance: 2^(-1/2.2) of every 8-bit value, to rounding.
  const cv::Mat dim = render(o);
  int compared = 0, off = 0;
  for (int y = 0; y < plain.rows; ++y) {
    for (int x = 0; x < plain.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        const int v = plain.at<cv::Vec3b>(y, x)[c];
        if (v < 40 || v > 250) continue;
        ++compared;
        const double expected = 255.0 * std::pow(0.5 * std::pow(v / 255.0, 2.2), 1.0 / 2.2);
        off += std::abs(dim.at<cv::Vec3b>(y, x)[c] - expected) > 1.0 ? 1 : 0;
      }
    }
  }
  EXPECT_GT(compared, 10000);
  EXPECT_EQ(off, 0);
  o = base;
  o.saturation = 0.0;
  const cv::Mat grey = render(o);
  for (int y = 0; y < grey.rows; ++y) {
    for (int x = 0; x < grey.cols; ++x) {
      const cv::Vec3b& p = grey.at<cv::Vec3b>(y, x);
      ASSERT_TRUE(p[0] == p[1] && p[1] == p[2]) << x << "," << y;
    }
  }
  // Blur: less gradient energy; highlights: brighter somewhere, darker nowhere.
  auto gradient_energy = [](const cv::Mat& bgr) {
    cv::Mat g, dx;
    cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
    cv::Sobel(g, dx, CV_32F, 1, 0);
    return cv::norm(dx);
  };
  o = base;
  o.blur_px = 1.0;
  EXPECT_LT(gradient_energy(render(o)), 0.8 * gradient_energy(plain));
  o = base;
  o.specular = 0.4;
  o.shininess = 20.0;
  const cv::Mat shiny = render(o);
  cv::Mat brighter, darker;
  cv::subtract(shiny, plain, brighter);
  cv::subtract(plain, shiny, darker);
  EXPECT_GT(cv::norm(brighter, cv::NORM_INF), 20.0);
  EXPECT_EQ(cv::norm(darker, cv::NORM_INF), 0.0);
  // A light from the subject's left (camera x, the image's right half): that cheek brighter.
  o = base;
  o.light_dir_head = Eigen::Vector3f(1.0f, 0.0f, 0.3f);
  o.ambient = 0.1;
  const cv::Mat side = render(o);
  cv::Mat g;
  cv::cvtColor(side, g, cv::COLOR_BGR2GRAY);
  const double image_left = cv::mean(g(cv::Rect(70, 120, 50, 60)))[0];
  const double image_right = cv::mean(g(cv::Rect(200, 120, 50, 60)))[0];
  EXPECT_GT(image_right, image_left + 20.0) << image_left << " vs " << image_right;
  SyntheticCameraOptions bad = base;
  bad.saturation = 2.0;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("saturation"), std::string::npos) << why;
}

// The varied training renders are deterministic from the seed and span far more appearance than
// the avatars' own: mouth-region brightness and lip-to-skin contrast across renders.
TEST(LipAppearance, VariedRendersAreDeterministicAndSpread) {
  LipDataOptions o;
  o.images = 40;
  o.starts_per_image = 1;
  o.first_identity = 4242;
  o.vary_appearance = true;
  const auto a = RenderLipTrainingSamples(Generic(), o);
  const auto b = RenderLipTrainingSamples(Generic(), o);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(cv::norm(a[i].color, b[i].color, cv::NORM_INF), 0.0) << i;
    ASSERT_EQ(a[i].start, b[i].start);
  }
  o.vary_appearance = false;
  const auto own = RenderLipTrainingSamples(Generic(), o);
  // Per render: the chin's grey level (12 px below the lowest landmark) and whether the lower lip
  // red differs from it by less than 6 grey levels.
  struct Spread {
    double lo = 1e9, hi = -1e9;
    int low_contrast = 0;
  };
  auto spread = [](const std::vector<LipTrainingSample>& samples) {
    Spread s;
    for (const auto& sample : samples) {
      cv::Mat g;
      cv::cvtColor(sample.color, g, cv::COLOR_BGR2GRAY);
      const Eigen::Vector2f lip_line = sample.truth[kLipLandmarkCount - 2];  // Lower lip line.
      float bottom = sample.truth[0].y();
      for (const auto& p : sample.truth) bottom = std::max(bottom, p.y());
      const cv::Point lip(static_cast<int>(lip_line.x()),
                          static_cast<int>(0.5f * (lip_line.y() + bottom)));
      const cv::Point chin(lip.x, static_cast<int>(bottom) + 12);
      if (chin.y >= g.rows - 2 || chin.x < 3 || chin.x >= g.cols - 3) continue;
      const double l = cv::mean(g(cv::Rect(lip.x - 2, lip.y - 1, 5, 3)))[0];
      const double c = cv::mean(g(cv::Rect(chin.x - 2, chin.y - 1, 5, 3)))[0];
      s.lo = std::min(s.lo, c);
      s.hi = std::max(s.hi, c);
      s.low_contrast += std::abs(l - c) < 6.0 ? 1 : 0;
    }
    return s;
  };
  const Spread varied = spread(a), plain = spread(own);
  std::printf(
      "chin grey level: own %.0f-%.0f, varied %.0f-%.0f; lips within 6 grey levels of "
      "the chin: own %d, varied %d of %zu\n",
      plain.lo, plain.hi, varied.lo, varied.hi, plain.low_contrast, varied.low_contrast, a.size());
  EXPECT_GT(varied.hi - varied.lo, 1.5 * (plain.hi - plain.lo));
  EXPECT_GT(varied.hi - varied.lo, 120.0);
  EXPECT_GE(varied.low_contrast, plain.low_contrast + 4);
}

// Graceful degradation with the committed regressor: a person tracked for 60 frames, a hand over
// the mouth in frames 20-39 of one sequence and the light all but out in the other. While the
// lips are hidden the confidence is low, the frames are flagged kLipsNotFound and tracking goes on
// from depth alone (the hand is drawn into the colour image only: a hand-like occluder the
// regressor was not trained on, its depth left to the tests of the robust fit); a dark frame whose
// lips are still found must have them right. Before and after, the lips are found.
TEST(LipConfidence, TrackingFallsBackToDepthWhileTheLipsAreHidden) {
  const std::filesystem::path sdm =
      std::filesystem::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> lips = LipRegressor::Load(sdm);
  ASSERT_TRUE(lips.ok()) << lips.message();
  const FaceModel avatar = MakeAvatar(Generic(), 11);
  const auto performance = RandomPerformance(11, 60, 30.0);
  for (const bool dark : {false, true}) {
    SyntheticCameraOptions o;
    o.seed = 11;
    SyntheticCamera camera(avatar, o);
    TrackerOptions options;
    options.landmark_sigma_px = 6.0;
    auto tracker =
        FaceTracker::Create(avatar, camera.intrinsics(), NominalCameraFromModel(avatar), options);
    ASSERT_TRUE(tracker.ok()) << tracker.message();
    SyntheticCameraOptions dim = o;
    dim.gain = 0.0005;  // The face about five grey levels above black, two of noise.
    SyntheticCamera dark_camera(avatar, dim);
    RgbdFrame frame, dark_frame;
    TrackResult r;
    std::vector<Eigen::Vector2f> start, marks;
    int flagged_hidden = 0, flagged_visible = 0, wrong = 0;
    double max_conf_hidden = 0.0, error_hidden = 0.0;
    for (int f = 0; f < 60; ++f) {
      camera.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
      const bool hidden = f >= 20 && f < 40;
      if (hidden && dark) {
        dark_camera.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &dark_frame);
        frame.color = dark_frame.color.clone();
      } else if (hidden) {
        // A hand: four fingers across the mouth, skin-coloured, shaded towards their edges.
        const auto& m = camera.landmarks();
        const int cx = static_cast<int>(0.5f * (m[0].x() + m[1].x()));
        const int cy = static_cast<int>(0.5f * (m[0].y() + m[1].y()));
        for (int k = 0; k < 4; ++k) {
          const cv::Point a(cx - 90, cy - 33 + 19 * k), b(cx + 90, cy - 30 + 19 * k);
          cv::line(frame.color, a, b, cv::Scalar(95, 130, 185), 17, cv::LINE_AA);
          cv::line(frame.color, a, b, cv::Scalar(120, 160, 215), 9, cv::LINE_AA);
        }
      }
      if (f == 0) (*tracker)->LockPose(frame);
      (*tracker)->ProjectLandmarks(r.x, &start);
      // As FindLips asks: a tracked start, the near cascade and its verifier.
      const float c = (*lips)->Predict(frame.color, start, &marks, LipStart::kTracked);
      (*tracker)->Track(frame, c >= kMinLipConfidence ? &marks : nullptr, &r);
      const bool flagged = (r.flags & kLipsNotFound) != 0;
      if (hidden) {
        flagged_hidden += flagged ? 1 : 0;
        wrong += !flagged && MeanLandmarkError(marks, camera.landmarks()) > 4.0 ? 1 : 0;
        max_conf_hidden = std::max(max_conf_hidden, static_cast<double>(c));
        for (int ch = kFirstLowerChannel; ch < kChannelCount; ++ch)
          error_hidden +=
              std::abs(r.weights[ch] - performance[f][ch]) / (20.0 * kLowerChannelCount);
        EXPECT_GT(r.confidence, 0.3) << "frame " << f;  // Depth alone still tracks.
      } else if (f >= 2) {
        flagged_visible += flagged ? 1 : 0;
      }
    }
    std::printf(
        "%s: hidden frames flagged %d of 20 (largest confidence %.2f, mean absolute "
        "error %.3f); visible frames flagged %d of 38\n",
        dark ? "dark" : "hand", flagged_hidden, max_conf_hidden, error_hidden, flagged_visible);
    // Measured with the committed regressor (its near cascade and verifier, as FindLips): hand
    // 20, dark 11 (largest confidence 0.22 / 0.65; version 3 through its full cascade 20 and 15,
    // 0.16 / 0.67; judged by the full cascade's verifier the near results gave 20 and 13;
    // dark lips it keeps are right, `wrong` below). Trained without the barred occluders it took
    // the hand for lips (0 of 20); in a near-black image the L2-normalised gradients of the noise
    // look like texture, so a few dark frames pass, fitted where the lips are.
    EXPECT_GE(flagged_hidden, dark ? 10 : 19);
    EXPECT_EQ(wrong, 0);  // Lips used while hidden were where the lips are.
    EXPECT_LE(flagged_visible, 3);
    EXPECT_LT(error_hidden, 0.15);
  }
}

}  // namespace
}  // namespace facecast::capture::face
