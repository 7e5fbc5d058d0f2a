// ICP, deformation transfer, personalisation, FACE.model, per-frame tracking accuracy on synthetic
// renders of known coefficients, and the allocation-free hot path (counting operator new).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "counting_allocator.h"
#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/files.h"
#include "linearisation_measure.h"

namespace facecast::capture::face {
namespace {

TEST(Icp, RecoversAKnownRigidTransform) {
  std::vector<Eigen::Vector3d> points, normals, source;
  const FaceMesh& m = Generic().neutral;
  for (int v = 0; v < m.vertex_count(); ++v) {
    if (m.positions[v].z() < 0.03f || Generic().parts[v] == VertexPart::kMouthInterior) continue;
    points.push_back(m.positions[v].cast<double>());
    normals.push_back(m.normals[v].cast<double>());
  }
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();
  truth.linear() =
      (Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.3, 1.0, 0.2).normalized())).toRotationMatrix();
  truth.translation() = Eigen::Vector3d(0.004, -0.003, 0.002);
  for (std::size_t i = 0; i < points.size(); i += 3) source.push_back(truth.inverse() * points[i]);
  PointToPlaneIcp icp(points, normals, 0.01);
  IcpOptions options;
  const IcpResult r = icp.Align(source, Eigen::Isometry3d::Identity(), options);
  EXPECT_NE(r.termination, IcpTermination::kNoCorrespondences);
  EXPECT_GT(r.fitness, 0.99);
  EXPECT_LT(r.inlier_rmse, 1e-5);
  EXPECT_LT((r.transformation.translation() - truth.translation()).norm(), 1e-4);
  EXPECT_LT(Eigen::AngleAxisd(r.transformation.linear().transpose() * truth.linear()).angle(),
            1e-3);
}

TEST(Icp, DegradesGracefullyWithoutOverlap) {
  std::vector<Eigen::Vector3d> points = {{0, 0, 0}, {0.01, 0, 0}, {0, 0.01, 0}},
                               normals(3, Eigen::Vector3d::UnitZ());
  PointToPlaneIcp icp(points, normals, 0.01);
  std::vector<Eigen::Vector3d> far(50, Eigen::Vector3d(1.0, 1.0, 1.0));
  Eigen::Isometry3d initial = Eigen::Isometry3d::Identity();
  initial.translation() = Eigen::Vector3d(0.5, 0, 0);
  const IcpResult r = icp.Align(far, initial, IcpOptions{});
  EXPECT_EQ(r.termination, IcpTermination::kNoCorrespondences);
  EXPECT_EQ(r.fitness, 0.0);
  EXPECT_EQ(r.correspondences, 0);
  EXPECT_TRUE(r.transformation.isApprox(initial));
}

TEST(Icp, AlignsTheModelToRenderedDepthFromANearbyPose) {
  const FaceModel avatar = MakeAvatar(Generic(), 4);
  SyntheticCamera camera(avatar, SyntheticCameraOptions{});
  RgbdFrame frame;
  camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &frame);
  Eigen::Isometry3f guess = camera.CameraFromModel();
  guess.translation() += Eigen::Vector3f(0.003, -0.002, 0.004);
  guess.linear() =
      Eigen::AngleAxisf(0.03f, Eigen::Vector3f::UnitY()).toRotationMatrix() * guess.linear();
  TrackerOptions options;
  options.lock_icp_iterations = 15;
  options.rim_margin_m = -1.0;  // This camera has no headset: the whole face is in view.
  auto tracker = FaceTracker::Create(avatar, camera.intrinsics(), guess, options);
  ASSERT_TRUE(tracker.ok()) << tracker.message();
  const IcpResult r = (*tracker)->LockPose(frame);
  EXPECT_GT(r.fitness, 0.9);
  EXPECT_LT(r.inlier_rmse, 0.001);
  const Eigen::Isometry3f error =
      (*tracker)->camera_from_model() * camera.CameraFromModel().inverse();
  EXPECT_LT(error.translation().norm(), 0.0007f);
  EXPECT_LT(Eigen::AngleAxisf(error.linear()).angle(), 0.005f);
}

TEST(DeformationTransfer, OntoTheSourceReproducesTheSourceExpressions) {
  const FaceModel& m = Generic();
  std::vector<std::vector<Eigen::Vector3f>> deltas(m.expressions.begin(), m.expressions.end());
  const auto out =
      TransferDeformations(m.neutral.positions, deltas, m.neutral.positions, m.neutral.indices);
  ASSERT_EQ(out.size(), deltas.size());
  for (int c = 0; c < kChannelCount; ++c) {
    float worst = 0.0f;
    for (int v = 0; v < m.neutral.vertex_count(); ++v)
      worst = std::max(worst, (out[c][v] - deltas[c][v]).norm());
    EXPECT_LT(worst, 1e-5f) << kChannels[c].name;  // 10 micrometres (float round trip of ~0.1 m).
  }
}

TEST(DeformationTransfer, OntoAScaledAndShiftedSourceScalesTheDeltas) {
  // Deformation gradients are invariant to uniform scale and translation, so the exact transfer
  // onto s * source + t is s * delta: an independent closed form.
  const FaceModel& m = Generic();
  std::vector<Eigen::Vector3f> target = m.neutral.positions;
  for (auto& p : target) p = 1.1f * p + Eigen::Vector3f(0.01f, -0.02f, 0.005f);
  const int jaw = *ChannelIndex("jawOpen"), smile = *ChannelIndex("mouthSmileLeft");
  std::vector<std::vector<Eigen::Vector3f>> deltas = {m.expressions[jaw], m.expressions[smile]};
  const auto out = TransferDeformations(m.neutral.positions, deltas, target, m.neutral.indices);
  for (int e = 0; e < 2; ++e) {
    float worst = 0.0f;
    for (int v = 0; v < m.neutral.vertex_count(); ++v)
      worst = std::max(worst, (out[e][v] - 1.1f * deltas[e][v]).norm());
    EXPECT_LT(worst, 2e-5f);
  }
}

TEST(Personalize, FitsIdentityAndPoseFromANeutralCapture) {
  const std::uint64_t identity = 7;
  const FaceModel truth = MakeAvatar(Generic(), identity);
  SyntheticCamera camera(truth, SyntheticCameraOptions{});
  std::vector<RgbdFrame> frames(5);
  for (int f = 0; f < 5; ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  const auto points = DepthPoints(frames, camera.intrinsics());
  Result<PersonalizeResult> r = Personalize(Generic(), points, PersonalizeOptions{});
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_GT(r->icp.fitness, 0.95);
  EXPECT_LT(r->icp.inlier_rmse, 0.001);
  ASSERT_GE(r->fit_rmse_m.size(), 2u);
  EXPECT_LE(r->fit_rmse_m.back(), r->fit_rmse_m.front() + 1e-6)
      << "the identity fit must not make the fit worse";
  // On the vertices the camera sees, b0 is closer to the true face than the mean face is.
  double err_mean = 0.0, err_fit = 0.0;
  int n = 0;
  const Eigen::Isometry3f pose = camera.CameraFromModel();
  const Eigen::Isometry3f fitted = r->face.camera_from_model;
  for (int v = 0; v < truth.neutral.vertex_count(); ++v) {
    const Eigen::Vector3f p = pose * truth.neutral.positions[v];
    if (truth.parts[v] == VertexPart::kMouthInterior || truth.neutral.normals[v].z() < 0.5f ||
        std::abs(p.x()) > 0.04f || std::abs(p.y()) > 0.03f) {
      continue;
    }
    err_mean += (pose * Generic().neutral.positions[v] - p).norm();
    err_fit += (fitted * r->face.model.neutral.positions[v] - p).norm();
    ++n;
  }
  ASSERT_GT(n, 200);
  std::printf("personalize: mean face %.3f mm, fitted %.3f mm from the true face (seen region)\n",
              1000 * err_mean / n, 1000 * err_fit / n);
  EXPECT_LT(err_fit / n, 0.6 * err_mean / n);
  EXPECT_LT(err_fit / n, 0.0008);
  // The transferred expressions are those of the generic model where the shape did not change much.
  const int jaw = *ChannelIndex("jawOpen");
  EXPECT_GT(r->face.model.expressions[jaw][truth.landmarks[16]].norm(), 0.01f);

  // FACE.model round trip and corruption.
  const auto path = std::filesystem::temp_directory_path() /
                    ("facecast_face_" + std::to_string(::getpid()) + ".model");
  ASSERT_TRUE(SavePersonalFace(r->face, path).ok());
  Result<PersonalFace> back = LoadPersonalFace(path);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->model.neutral.positions, r->face.model.neutral.positions);
  EXPECT_EQ(back->identity, r->face.identity);
  EXPECT_TRUE(back->camera_from_model.isApprox(r->face.camera_from_model));
  std::string bytes = *ReadFile(path);
  bytes[bytes.size() / 3] ^= 1;
  ASSERT_TRUE(WriteFileAtomically(path, bytes).ok());
  Result<PersonalFace> bad = LoadPersonalFace(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("checksum"), std::string::npos) << bad.message();
  std::filesystem::remove(path);
}

struct Accuracy {
  double mean_abs = 0.0;
  std::array<double, kChannelCount> per_channel{};
};

// Renders `frames` of a random performance of avatar `identity` and tracks them with the true
// model.
Accuracy TrackSynthetic(std::uint64_t identity, int frames, bool noisy, bool landmarks,
                        long* allocations = nullptr) {
  const FaceModel avatar = MakeAvatar(Generic(), identity);
  SyntheticCamera camera(avatar, noisy ? SyntheticCameraOptions{} : Clean());
  const auto performance = RandomPerformance(identity, frames, 30.0);
  auto tracker = FaceTracker::Create(avatar, camera.intrinsics(), NominalCameraFromModel(avatar),
                                     TrackerOptions{});
  EXPECT_TRUE(tracker.ok()) << tracker.message();
  Accuracy acc;
  RgbdFrame frame;
  TrackResult result;
  std::vector<Eigen::Vector2f> marks;
  for (int f = 0; f < frames; ++f) {
    camera.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    marks = camera.landmarks();
    if (f == 0) (*tracker)->LockPose(frame);
    const long before = facecast::testing::AllocationCount();
    (*tracker)->Track(frame, landmarks ? &marks : nullptr, &result);
    if (allocations && f == 2) {
      *allocations = facecast::testing::AllocationCount() - before;
    }
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      const double e = std::abs(result.weights[c] - performance[f][c]);
      acc.per_channel[c] += e / frames;
      acc.mean_abs += e / frames / kLowerChannelCount;
    }
    EXPECT_GE(result.x.minCoeff(), 0.0);
    EXPECT_LE(result.x.maxCoeff(), 1.0);
  }
  return acc;
}

TEST(Tracking, RecoversKnownCoefficientsNoiseFreeWithLipFeatures) {
  const Accuracy a = TrackSynthetic(11, 60, false, true);
  std::printf("noise-free, true lip features: mean abs error %.3f\n", a.mean_abs);
  EXPECT_LT(a.mean_abs, 0.08);
  EXPECT_LT(a.per_channel[*ChannelIndex("jawOpen")], 0.03);
}

TEST(Tracking, RecoversKnownCoefficientsWithNoiseAndLipFeatures) {
  const Accuracy a = TrackSynthetic(12, 60, true, true);
  std::printf("noisy, true lip features: mean abs error %.3f\n", a.mean_abs);
  EXPECT_LT(a.mean_abs, 0.09);
  EXPECT_LT(a.per_channel[*ChannelIndex("jawOpen")], 0.04);
}

TEST(Tracking, DepthAloneTracksTheJaw) {
  const Accuracy a = TrackSynthetic(13, 60, true, false);
  std::printf("noisy, depth only: mean abs error %.3f, jawOpen %.3f\n", a.mean_abs,
              a.per_channel[*ChannelIndex("jawOpen")]);
  EXPECT_LT(a.per_channel[*ChannelIndex("jawOpen")], 0.06);
  EXPECT_LT(a.mean_abs, 0.3);
}

TEST(Tracking, EndToEndOnAHeldOutPersonWithPersonalisationAndTheCommittedRegressor) {
  // The whole per-user path: neutral capture -> personalize -> track with the regressed lip
  // features, for a person (identity 31337, expressions transferred onto their face) the regressor
  // never saw.
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  const std::filesystem::path sdm =
      std::filesystem::path(source ? source : "") / "assets/face/facecast_lips.sdm";
  if (!std::filesystem::exists(sdm)) GTEST_SKIP() << sdm << " not found";
  Result<std::unique_ptr<LipRegressor>> regressor = LipRegressor::Load(sdm);
  ASSERT_TRUE(regressor.ok()) << regressor.message();
  const FaceModel person = OurPerson31337();
  SyntheticCamera camera(person, SyntheticCameraOptions{});
  Result<PersonalizeResult> personal = PersonaliseFromNeutral(camera);
  ASSERT_TRUE(personal.ok()) << personal.message();
  auto tracker = FaceTracker::Create(personal->face.model, camera.intrinsics(),
                                     personal->face.camera_from_model, TrackerOptions{});
  ASSERT_TRUE(tracker.ok()) << tracker.message();
  const int frames = 90;
  const auto performance = RandomPerformance(31337, frames, 30.0);
  RgbdFrame frame;
  TrackResult r;
  std::vector<Eigen::Vector2f> start, marks;
  double error = 0.0, landmark_error = 0.0;
  for (int f = 0; f < frames; ++f) {
    camera.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    if (f == 0) (*tracker)->LockPose(frame);
    (*tracker)->ProjectLandmarks(r.x, &start);
    (*regressor)->Predict(frame.color, start, &marks);
    landmark_error += MeanLandmarkError(marks, camera.landmarks()) / frames;
    (*tracker)->Track(frame, &marks, &r);
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
      error += std::abs(r.weights[c] - performance[f][c]) / (frames * kLowerChannelCount);
  }
  std::printf(
      "end to end (personalised, regressed lips): mean abs error %.3f, landmark error %.2f px\n",
      error, landmark_error);
  EXPECT_LT(error, 0.12);
  EXPECT_LT(landmark_error, 4.0);
}

// Large combined motions on our own face, known synthetic truth (avatar 7 through the headset as
// its own rig, a random performance with 60 % of the keys active, every lower channel up to 1): the
// depth term's normals must follow the expression. With the neutral's normals the residual is
// measured along the wrong direction once the surface turns (measured, 300 frames: mean absolute
// error 0.141 against 0.078, RMSE 0.245 against 0.129, correlation 0.62 against 0.84).
TEST(Tracking, LargeMotionsNeedTheNormalsToFollowTheExpression) {
  const FaceModel person = MakeAvatar(Generic(), 7, true);
  const auto performance = RandomPerformance(7, 300, 30.0, 0.6);
  std::vector<linearisation_test::Variant> variants(2);
  variants[1].options.sample_normals = "neutral";
  const std::vector<linearisation_test::VariantFigures> fig =
      linearisation_test::TrackVariants(person, performance, 6, variants, false);
  ASSERT_EQ(fig.size(), 2u);
  double error[2] = {0.0, 0.0};
  for (int i = 0; i < 2; ++i)
    for (std::size_t f = 0; f < performance.size(); ++f)
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
        error[i] += std::abs(fig[i].estimates[f][c] - performance[f][c]) /
                    (performance.size() * kLowerChannelCount);
  std::printf(
      "large motions, our own face as its own rig, depth only: mean abs error %.3f (RMSE %.4f, "
      "correlation %.3f), with the neutral's normals %.3f (%.4f, %.3f)\n",
      error[0], fig[0].score.rmse, fig[0].score.correlation, error[1], fig[1].score.rmse,
      fig[1].score.correlation);
  EXPECT_LT(fig[0].score.rmse, 0.75 * fig[1].score.rmse);
  EXPECT_GT(fig[0].score.correlation, fig[1].score.correlation + 0.1);
}

TEST(Tracking, TrackAllocatesNothing) {
  long allocations = -1;
  TrackSynthetic(14, 4, true, true, &allocations);
  EXPECT_EQ(allocations, 0);
}

TEST(Tracking, FrameWithoutDepthKeepsTheWeightsWithZeroConfidence) {
  const FaceModel avatar = MakeAvatar(Generic(), 2);
  SyntheticCamera camera(avatar, Clean());
  auto tracker = FaceTracker::Create(avatar, camera.intrinsics(), NominalCameraFromModel(avatar),
                                     TrackerOptions{});
  ASSERT_TRUE(tracker.ok());
  RgbdFrame frame;
  std::array<float, kChannelCount> w{};
  w[*ChannelIndex("jawOpen")] = 0.3f;
  camera.Render(w, Eigen::Isometry3f::Identity(), 0.0, &frame);
  TrackResult r;
  for (int i = 0; i < 5; ++i) (*tracker)->Track(frame, nullptr, &r);
  const TrackedWeights before = r.x;
  frame.depth.setTo(0);
  (*tracker)->Track(frame, nullptr, &r);
  EXPECT_EQ(r.confidence, 0.0);
  EXPECT_EQ(r.associated, 0);
  EXPECT_TRUE(r.x.isApprox(before));
}

// The depth term weighs as TrackerOptions::depth_equivalent_samples samples whatever --samples
// is (each of N samples counts depth_equivalent_samples / N). One channel alone (the others taken
// out of the model), one noise-free frame of it at w = 0.3 fitted from 0 at the exact pose, with a
// tight temporal prior (st = 0.03) and no activation cost: the fit is the scalar shrinkage
// x = a w / (a + 1/st^2 + 1/sp^2), so x / (w - x) is proportional to the data's information a.
// Going from 400 to 3200 samples must leave it where it was; with every sample counting in full
// (depth_equivalent_samples = N, the former model) it grows about eightfold.
TEST(Tracking, TheNumberOfSamplesDoesNotMoveTheBalanceAgainstThePriors) {
  for (const char* name : {"mouthStretchLeft", "mouthRollLower"}) {
    const int channel = *ChannelIndex(name);
    FaceModel avatar = MakeAvatar(Generic(), 7, true);
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      if (c == channel) continue;
      avatar.has_expression[c] = false;
      std::fill(avatar.expressions[c].begin(), avatar.expressions[c].end(),
                Eigen::Vector3f::Zero());
    }
    SyntheticCamera camera(avatar, Clean());
    std::array<float, kChannelCount> w{};
    w[channel] = 0.3f;
    RgbdFrame frame;
    camera.Render(w, Eigen::Isometry3f::Identity(), 0.0, &frame);
    // x / (w - x) of the fit with `samples` samples.
    auto information = [&](int samples, bool each_in_full) {
      TrackerOptions o;
      o.lock_icp_iterations = 0;  // The camera's pose: only the balance is tested.
      o.pose_memory_frames = 0;
      o.max_samples = samples;
      o.temporal_sigma = 0.03;
      o.activation_cost = 0.0;
      if (each_in_full) o.depth_equivalent_samples = samples;
      auto tracker = FaceTracker::Create(avatar, camera.intrinsics(), camera.CameraFromModel(), o);
      EXPECT_TRUE(tracker.ok()) << tracker.message();
      TrackResult r;
      (*tracker)->Track(frame, nullptr, &r);
      const double x = r.x[channel - kFirstLowerChannel];
      EXPECT_GT(x, 0.02) << name;
      EXPECT_LT(x, 0.28) << name << ": the prior must matter for the test to see the balance";
      return x / (0.3 - x);
    };
    const double now = information(3200, false) / information(400, false);
    const double before = information(3200, true) / information(400, true);
    std::printf("%s: data information at 3200 / 400 samples %.2f (each sample in full: %.2f)\n",
                name, now, before);
    EXPECT_GT(now, 0.8) << name;
    EXPECT_LT(now, 1.25) << name;
    EXPECT_GT(before, 4.0) << name << ": the test would not see the former model";
  }
}

// The temporal prior's delay in closed form, and the constant-velocity prediction that removes
// it. One channel alone (as above), noise-free, the exact pose, no output filter, a flat prior
// towards 0 and no activation cost, a tight st, small weights (the fit is near linear there): the
// fit is x_t = (a g w_t + x_pred / st^2) / (a + 1 / st^2), g w the static response (what the fit
// converges to on a still frame, just under w). From 0 on a still frame, a st^2 = x_1 / (x_inf -
// x_1); on a ramp the first-order prior (x_pred = x_{t-1}) settles 1 / (a st^2) frames behind the
// static response, and the constant-velocity prediction (gain 1: x_pred = 2 x_{t-1} - x_{t-2}),
// exact on a ramp, at about none.
TEST(Tracking, TheTemporalPriorsDelayOnARampMatchesItsClosedForm) {
  const int channel = *ChannelIndex("mouthRollLower");
  const int k = channel - kFirstLowerChannel;
  FaceModel avatar = MakeAvatar(Generic(), 7, true);
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    if (c == channel) continue;
    avatar.has_expression[c] = false;
    std::fill(avatar.expressions[c].begin(), avatar.expressions[c].end(), Eigen::Vector3f::Zero());
  }
  SyntheticCamera camera(avatar, Clean());
  auto make = [&](double velocity_gain) {
    TrackerOptions o;
    o.lock_icp_iterations = 0;
    o.pose_memory_frames = 0;
    o.temporal_sigma = 0.03;
    o.prior_sigma = 100.0;
    o.activation_cost = 0.0;
    o.output_min_cutoff_hz = 0.0;
    o.temporal_velocity_gain = velocity_gain;
    // The closed form is for a measurement linear in the weights: the depth term's normals held
    // at the neutral's. With the default linear normals the response to a ramp of the lip roll
    // is less linear still (measured: first order 0.80 frames against the closed form's 1.15,
    // constant velocity 0.57), and constant velocity is off by default.
    o.sample_normals = "neutral";
    auto tracker = FaceTracker::Create(avatar, camera.intrinsics(), camera.CameraFromModel(), o);
    EXPECT_TRUE(tracker.ok()) << tracker.message();
    return std::move(*tracker);
  };
  RgbdFrame frame;
  TrackResult r;
  std::array<float, kChannelCount> w{};
  // The first step and the static response of a still frame at weight `value`.
  auto still = [&](double value, double* first) {
    w[channel] = static_cast<float>(value);
    camera.Render(w, Eigen::Isometry3f::Identity(), 0.0, &frame);
    auto tracker = make(0.0);
    for (int f = 0; f < 150; ++f) {
      tracker->Track(frame, nullptr, &r);
      if (f == 0 && first != nullptr) *first = r.x[k];
    }
    return r.x[k];
  };
  double x1 = 0.0;
  const double x_inf = still(0.06, &x1);
  const double expected_delay = (x_inf - x1) / x1;  // 1 / (a st^2).
  const double slope = 0.0015, end = 0.0015 * 80;   // Per frame: 0 -> 0.12 over 80 frames.
  const double end_response = still(end, nullptr);
  auto ramp_delay = [&](double velocity_gain) {
    auto tracker = make(velocity_gain);
    for (int f = 0; f <= 80; ++f) {
      w[channel] = static_cast<float>(slope * f);
      camera.Render(w, Eigen::Isometry3f::Identity(), f / 30.0, &frame);
      tracker->Track(frame, nullptr, &r);
    }
    return (end_response - r.x[k]) / (slope * end_response / end);
  };
  const double first_order = ramp_delay(0.0), constant_velocity = ramp_delay(1.0);
  std::printf(
      "ramp delay: first-order prior %.2f frames (closed form %.2f), constant velocity %.2f; "
      "static gain %.3f\n",
      first_order, expected_delay, constant_velocity, end_response / end);
  EXPECT_GT(expected_delay, 0.5) << "the prior must be tight enough to delay";
  EXPECT_NEAR(first_order, expected_delay, 0.3 * expected_delay);
  // Measured 0.89 (closed form 1.13) and 0.39: the fit is only near linear, the re-associated
  // depth's response to a moving lip not quite the static one, so the prediction halves the delay
  // rather than removing it.
  EXPECT_LT(std::abs(constant_velocity), 0.6 * first_order);
}

// The output filter against closed forms. With beta = 0 it is a first-order low-pass filter: a
// unit step reads 1 - (1 - alpha)^n after n samples, and a ramp of slope r per sample settles at a
// lag of (1 - alpha) / alpha samples (r L behind). With beta > 0 the speed estimate, taken against
// the last output, settles at r (1 + L) / dt, so the lag solves L = (1 - a(f)) / a(f) with
// f = min_cutoff + beta r (1 + L) / dt: shorter.
TEST(OneEuro, MatchesTheFirstOrderFilterAndItsRampLagInClosedForm) {
  const double dt = 1.0 / 30.0;
  OneEuroOptions o;
  o.min_cutoff_hz = 1.0;
  OneEuroFilter<2> step(o);
  const double alpha = OneEuroAlpha(1.0, dt);
  EXPECT_NEAR(alpha, 1.0 / (1.0 + 30.0 / (2.0 * 3.14159265358979)), 1e-12);
  step.Filter(Eigen::Vector2d(0.0, 0.5), 0.0);
  for (int n = 1; n <= 20; ++n) {
    const Eigen::Vector2d& y = step.Filter(Eigen::Vector2d(1.0, 0.5), n * dt);
    ASSERT_NEAR(y[0], 1.0 - std::pow(1.0 - alpha, n), 1e-12) << n;
    ASSERT_NEAR(y[1], 0.5, 1e-15) << "a still channel stays";
  }
  auto ramp_lag = [&](double beta) {
    OneEuroOptions ro = o;
    ro.beta = beta;
    OneEuroFilter<1> f(ro);
    const double r = 0.01;  // Per sample: 0.3 per second.
    double y = 0.0;
    for (int k = 0; k <= 600; ++k) y = f.Filter(Eigen::Matrix<double, 1, 1>(r * k), k * dt)[0];
    return (r * 600 - y) / r;
  };
  EXPECT_NEAR(ramp_lag(0.0), (1.0 - alpha) / alpha, 1e-6);
  // The fixed point for beta = 10 by bisection on L.
  const double beta = 10.0, r = 0.01;
  double lo = 0.0, hi = 10.0;
  for (int i = 0; i < 200; ++i) {
    const double l = 0.5 * (lo + hi);
    const double a = OneEuroAlpha(1.0 + beta * r * (1.0 + l) / dt, dt);
    ((1.0 - a) / a > l ? lo : hi) = l;
  }
  const double lag = ramp_lag(beta);
  std::printf("one-euro ramp lag: %.3f samples at beta 0, %.3f at beta 10 (closed form %.3f)\n",
              ramp_lag(0.0), lag, lo);
  EXPECT_NEAR(lag, lo, 1e-4);
  EXPECT_LT(lag, 0.5 * ramp_lag(0.0));
  // A time that does not advance, or a gap of over a second, starts afresh.
  OneEuroFilter<1> gap(o);
  gap.Filter(Eigen::Matrix<double, 1, 1>(0.0), 0.0);
  EXPECT_LT(gap.Filter(Eigen::Matrix<double, 1, 1>(1.0), dt)[0], 0.5);
  EXPECT_EQ(gap.Filter(Eigen::Matrix<double, 1, 1>(1.0), 5.0)[0], 1.0);
  EXPECT_EQ(gap.Filter(Eigen::Matrix<double, 1, 1>(0.25), 5.0)[0], 0.25);
}

// The tracker shows its fit through that filter (TrackerOptions' default), and only shows it:
// TrackResult::weights is the filter run over TrackResult::x, x itself is the fit's; with the
// filter off the two are the same.
TEST(Tracking, TheOutputIsTheFitThroughTheOneEuroFilter) {
  const FaceModel avatar = MakeAvatar(Generic(), 12);
  SyntheticCamera camera(avatar, SyntheticCameraOptions{});
  const auto performance = RandomPerformance(12, 40, 30.0);
  for (const bool filtered : {true, false}) {
    TrackerOptions o;
    if (!filtered) o.output_min_cutoff_hz = 0.0;
    EXPECT_GT(TrackerOptions{}.output_min_cutoff_hz, 0.0) << "on by default";
    auto tracker =
        FaceTracker::Create(avatar, camera.intrinsics(), NominalCameraFromModel(avatar), o);
    ASSERT_TRUE(tracker.ok()) << tracker.message();
    OneEuroOptions eo;
    eo.min_cutoff_hz = o.output_min_cutoff_hz;
    eo.beta = o.output_beta;
    eo.speed_cutoff_hz = o.output_speed_cutoff_hz;
    OneEuroFilter<kTrackedCount> reference(eo);
    RgbdFrame frame;
    TrackResult r;
    double largest_difference = 0.0;
    for (int f = 0; f < 40; ++f) {
      camera.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
      if (f == 0) (*tracker)->LockPose(frame);
      (*tracker)->Track(frame, nullptr, &r);
      const TrackedWeights& want = filtered ? reference.Filter(r.x, frame.time_s) : r.x;
      for (int c = 0; c < kTrackedCount; ++c) {
        ASSERT_NEAR(r.weights[kFirstLowerChannel + c], want[c], 1e-6) << "frame " << f;
        largest_difference = std::max<double>(
            largest_difference,
            std::abs(r.weights[kFirstLowerChannel + c] - static_cast<float>(r.x[c])));
      }
    }
    if (filtered)
      EXPECT_GT(largest_difference, 0.01) << "the filter changes what is shown";
    else
      EXPECT_EQ(largest_difference, 0.0);
  }
}

TEST(LipRegressor, LearnsFromRendersAndGeneralisesToNewIdentities) {
  LipDataOptions train;
  train.images = 120;
  train.first_identity = 500;
  LipDataOptions test = train;
  test.images = 25;
  test.first_identity = 700000;
  test.starts_per_image = 1;
  const auto samples = RenderLipTrainingSamples(Generic(), train);
  const auto held = RenderLipTrainingSamples(Generic(), test);
  Result<std::unique_ptr<LipRegressor>> reg = LipRegressor::Train(samples, LipTrainingOptions{});
  ASSERT_TRUE(reg.ok()) << reg.message();
  double before = 0.0, after = 0.0;
  std::vector<Eigen::Vector2f> out;
  for (const auto& s : held) {
    (*reg)->Predict(s.color, s.start, &out);
    before += MeanLandmarkError(s.start, s.truth) / held.size();
    after += MeanLandmarkError(out, s.truth) / held.size();
  }
  std::printf("lip regressor (120 renders): held-out %.2f px -> %.2f px\n", before, after);
  EXPECT_LT(after, 0.7 * before);
  // Save/load gives the same predictions; Predict allocates nothing.
  const auto path = std::filesystem::temp_directory_path() /
                    ("facecast_lips_" + std::to_string(::getpid()) + ".sdm");
  ASSERT_TRUE((*reg)->Save(path).ok());
  Result<std::unique_ptr<LipRegressor>> back = LipRegressor::Load(path);
  ASSERT_TRUE(back.ok()) << back.message();
  std::vector<Eigen::Vector2f> again(held[0].start.size());
  (*reg)->Predict(held[0].color, held[0].start, &out);
  const long allocations_before = facecast::testing::AllocationCount();
  (*back)->Predict(held[0].color, held[0].start, &again);
  EXPECT_EQ(facecast::testing::AllocationCount() - allocations_before, 0);
  for (std::size_t k = 0; k < out.size(); ++k) EXPECT_EQ(out[k], again[k]);
  std::string bytes = *ReadFile(path);
  ASSERT_TRUE(WriteFileAtomically(path, bytes.substr(0, bytes.size() / 2)).ok());
  EXPECT_FALSE(LipRegressor::Load(path).ok());
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace facecast::capture::face
