// How the tracker's landmark term uses the lips (issue 9 point 3 / 5): the robust landmark term
// against known truth on our own avatar (a few landmarks far off the lips, as a regressor that
// lost part of the mouth gives them, must not drag the weights).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/tracker.h"

namespace facecast::capture::face {
namespace {

// The scale that keeps the real heads' personal models at depth alone's RMSE and neutral
// (capture/face/README.md, "What the lips could add").
constexpr double kRobustPx = 4.0;

// Mean absolute error over the lower channels of avatar 7 tracked through a noisy camera with the
// true landmarks, `outliers` of them (corners first) moved `off_px` to the lower right every frame.
double TrackWithOutliers(int outliers, double off_px, double robust_px) {
  const FaceModel avatar = MakeAvatar(Generic(), 7);
  SyntheticCamera camera(avatar, SyntheticCameraOptions{});
  const auto performance = RandomPerformance(7, 90, 30.0);
  TrackerOptions o;
  o.landmark_sigma_px = 2.0;  // Trusted, as our own renders' lips deserve (the regressor's 1.4 px).
  o.landmark_robust_px = robust_px;
  auto tracker =
      FaceTracker::Create(avatar, camera.intrinsics(), NominalCameraFromModel(avatar), o);
  EXPECT_TRUE(tracker.ok()) << tracker.message();
  if (!tracker.ok()) return 1.0;
  RgbdFrame frame;
  TrackResult r;
  double error = 0.0;
  for (std::size_t f = 0; f < performance.size(); ++f) {
    camera.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    std::vector<Eigen::Vector2f> marks = camera.landmarks();
    for (int j = 0; j < outliers; ++j)
      marks[j] += Eigen::Vector2f(static_cast<float>(off_px), static_cast<float>(off_px));
    if (f == 0) (*tracker)->LockPose(frame);
    (*tracker)->Track(frame, &marks, &r);
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
      error += std::abs(r.weights[c] - performance[f][c]) / (performance.size() * kTrackedCount);
  }
  return error;
}

TEST(LandmarkTerm, TheRobustTermKeepsFarOffLandmarksFromDraggingTheWeights) {
  const double clean = TrackWithOutliers(0, 0.0, 0.0);
  const double clean_robust = TrackWithOutliers(0, 0.0, 4.0);
  const double dragged = TrackWithOutliers(3, 20.0, 0.0);
  const double robust = TrackWithOutliers(3, 20.0, 4.0);
  std::printf(
      "avatar 7, true landmarks at 2 px: mean abs error %.4f (robust 4 px: %.4f); corners and "
      "one more 20 px off: least squares %.4f, robust %.4f\n",
      clean, clean_robust, dragged, robust);
  // The reference is the same fit with every landmark true: the robust term gives the outliers
  // almost no pull (at 28 px from the model, weight (1 + 49)^-2), so it lands near it, while least
  // squares bends the mouth towards them.
  EXPECT_GT(dragged, clean + 0.02);
  EXPECT_LT(robust, clean + 0.01);
  // With nothing to reject it costs (nearly) nothing: the residuals of true landmarks are a
  // fraction of the scale.
  EXPECT_LT(clean_robust, clean + 0.005);
}

// Our own held-out person (31337, personalised from 5 neutral frames; tracking_test's end-to-end
// case), 90 frames with the committed regressor's lips at 6 px: least squares gains on depth alone
// (our renders' lips are found to ~2 px), and the robust term is no worse than depth alone, though
// at 4 px it keeps little of that gain: the price of the real heads' protection (measured on
// merged main: depth 0.0646, least squares 0.0484, robust 4 px 0.0499; when this test was written
// 0.0360, 0.0335, 0.0356, and 0.0345 / 0.0341 at 6 / 8 px).
TEST(LandmarkTerm, OurOwnPersonWithTheRobustTermIsNoWorseThanDepthAlone) {
  const std::filesystem::path sdm =
      std::filesystem::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> regressor = LipRegressor::Load(sdm);
  ASSERT_TRUE(regressor.ok()) << regressor.message();
  const FaceModel person = OurPerson31337();
  SyntheticCamera camera(person, SyntheticCameraOptions{});
  Result<PersonalizeResult> personal = PersonaliseFromNeutral(camera);
  ASSERT_TRUE(personal.ok()) << personal.message();
  const int frames = 90;
  const auto performance = RandomPerformance(31337, frames, 30.0);
  double error[3] = {0.0, 0.0, 0.0};  // Depth alone, least squares, robust.
  for (int variant = 0; variant < 3; ++variant) {
    TrackerOptions o;
    o.landmark_robust_px = variant == 2 ? kRobustPx : 0.0;
    auto tracker = FaceTracker::Create(personal->face.model, camera.intrinsics(),
                                       personal->face.camera_from_model, o);
    ASSERT_TRUE(tracker.ok()) << tracker.message();
    SyntheticCamera render(person, SyntheticCameraOptions{});
    RgbdFrame frame;
    TrackResult r;
    std::vector<Eigen::Vector2f> start, marks;
    for (int f = 0; f < frames; ++f) {
      render.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
      if (f == 0) (*tracker)->LockPose(frame);
      const std::vector<Eigen::Vector2f>* lips =
          variant == 0 ? nullptr : FindLips(**tracker, **regressor, frame, r.x, &start, &marks);
      (*tracker)->Track(frame, lips, &r);
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
        error[variant] += std::abs(r.weights[c] - performance[f][c]) / (frames * kTrackedCount);
    }
  }
  std::printf(
      "our person 31337 personalised, mean abs error: depth alone %.4f, regressed lips at 6 px "
      "%.4f, with the robust term (%.0f px) %.4f\n",
      error[0], error[1], kRobustPx, error[2]);
  EXPECT_LT(error[1], error[0] - 0.001);
  EXPECT_LT(error[2], error[0] + 0.001);
}

TEST(LandmarkTerm, TheRobustScaleIsValidated) {
  TrackerOptions o;
  std::string why;
  o.landmark_robust_px = -1.0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("landmark_robust_px"), std::string::npos) << why;
  o.landmark_robust_px = 3.0;
  EXPECT_TRUE(o.IsValid(&why)) << why;
}

}  // namespace
}  // namespace facecast::capture::face
