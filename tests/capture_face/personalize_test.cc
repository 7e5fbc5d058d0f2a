// Personalisation's non-rigid refinement of b0 (personalize.h, RefineNeutral) on a face of known
// shape that the identity model cannot represent, and the median-depth noise estimate.
#include "facecast/capture/face/personalize.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/synthetic_camera.h"

namespace facecast::capture::face {
namespace {

// A face the identity model cannot represent (avatar 7 plus a 3 mm bump on the chin and a
// 2 mm dent in one cheek, both outside the identity span): the refinement brings b0 to the depth
// noise and to the true surface, which the identity fit alone does not.
TEST(Personalize, RefinementReachesAFaceOutsideTheIdentityModel) {
  FaceModel truth = MakeAvatar(Generic(), 7);
  const Eigen::Vector3f mouth = MouthCentre(truth);
  auto bump = [&](const Eigen::Vector3f& p) {
    const Eigen::Vector3f chin = mouth + Eigen::Vector3f(0.0f, -0.035f, 0.0f);
    const Eigen::Vector3f cheek = mouth + Eigen::Vector3f(0.035f, 0.01f, 0.0f);
    const Eigen::Vector2f dc = (p - chin).head<2>(), dk = (p - cheek).head<2>();
    return 0.003f * std::exp(-dc.squaredNorm() / (2 * 0.008f * 0.008f)) -
           0.002f * std::exp(-dk.squaredNorm() / (2 * 0.01f * 0.01f));
  };
  for (int v = 0; v < truth.neutral.vertex_count(); ++v) {
    if (truth.neutral.normals[v].z() > 0.3f)
      truth.neutral.positions[v] += bump(truth.neutral.positions[v]) * truth.neutral.normals[v];
  }
  ComputeNormals(truth.neutral.positions, truth.neutral.indices, &truth.neutral.normals);
  SyntheticCamera camera(truth, SyntheticCameraOptions{});
  std::vector<RgbdFrame> frames(10);
  for (int f = 0; f < 10; ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  const auto points = DepthPoints(frames, camera.intrinsics());
  const double noise = MedianDepthNoise(frames, camera.intrinsics());
  PersonalizeOptions rigid_span;
  rigid_span.refine.rounds = 0;
  Result<PersonalizeResult> plain = Personalize(Generic(), points, rigid_span);
  Result<PersonalizeResult> refined = Personalize(Generic(), points, PersonalizeOptions{});
  ASSERT_TRUE(plain.ok()) << plain.message();
  ASSERT_TRUE(refined.ok()) << refined.message();
  EXPECT_EQ(plain->neutral_residual_m, plain->identity_residual_m);
  EXPECT_GT(refined->refined_vertices, 500);
  // Distance of the seen vertices (the bumps' neighbourhood) from the true surface along its normal
  // (the depth says nothing about sliding along it), camera frame.
  auto error = [&](const PersonalFace& face) {
    double sum = 0.0;
    int n = 0;
    for (int v = 0; v < truth.neutral.vertex_count(); ++v) {
      if (truth.parts[v] == VertexPart::kMouthInterior || truth.neutral.normals[v].z() < 0.5f ||
          std::abs(bump(truth.neutral.positions[v])) < 0.0005f) {
        continue;
      }
      const Eigen::Vector3f p = camera.CameraFromModel() * truth.neutral.positions[v];
      const Eigen::Vector3f normal = camera.CameraFromModel().linear() * truth.neutral.normals[v];
      sum += std::abs(normal.dot(face.camera_from_model * face.model.neutral.positions[v] - p));
      ++n;
    }
    EXPECT_GT(n, 50);
    return sum / std::max(n, 1);
  };
  const double e_plain = error(plain->face), e_refined = error(refined->face);
  std::printf(
      "refinement: residual %.3f -> %.3f mm (median depth noise %.3f mm); bump region %.3f -> "
      "%.3f mm from the truth\n",
      1000 * plain->neutral_residual_m, 1000 * refined->neutral_residual_m, 1000 * noise,
      1000 * e_plain, 1000 * e_refined);
  EXPECT_GT(noise, 0.1e-3);
  EXPECT_LT(noise, 0.5e-3);
  EXPECT_GT(plain->neutral_residual_m, 1.25 * noise) << "the bumps are outside the identity span";
  EXPECT_LT(refined->neutral_residual_m, 1.2 * noise);
  EXPECT_LT(refined->neutral_robust_residual_m, 1.2 * noise);
  EXPECT_LT(refined->neutral_robust_residual_m, plain->neutral_robust_residual_m);
  EXPECT_EQ(plain->neutral_robust_residual_m, plain->identity_robust_residual_m);
  EXPECT_LT(e_refined, 0.5 * e_plain);
  // Noise-free frames have no noise to estimate.
  SyntheticCamera clean(truth, Clean());
  std::vector<RgbdFrame> still(3);
  for (int f = 0; f < 3; ++f) clean.Render({}, Eigen::Isometry3f::Identity(), 0.0, &still[f]);
  EXPECT_LT(MedianDepthNoise(still, clean.intrinsics()), 1e-6);
}

// Through a headset (its body hides the face above mid-nose and its inside is in the depth, the
// seat a few mm and degrees off nominal), on three people and wearings: the rim is found in the
// depth where the camera put it, and with the depth above it dropped b0's lower-face vertices land
// within 1 mm of the truth's (0.6-0.9 mm measured) and b0 sits at the depth noise; taking the
// headset's inside as face (rim_margin_m < 0) the rigid fit is pulled towards it and b0's vertices
// end 4-13 mm off, which the refinement hides in the residual.
TEST(Personalize, DropsTheHeadsetBodysDepthAboveItsRim) {
  for (std::uint64_t person : {6u, 7u, 41u}) {
    const FaceModel truth = MakeAvatar(Generic(), person);
    SyntheticCameraOptions o;
    o.hmd = true;
    o.seat_mm = o.seat_deg = 3.0;
    o.seed = person;
    SyntheticCamera camera(truth, o);
    std::vector<RgbdFrame> frames(6);
    for (int f = 0; f < 6; ++f)
      camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
    const auto points = DepthPoints(frames, camera.intrinsics());
    const double noise = MedianDepthNoise(frames, camera.intrinsics());
    PersonalizeOptions whole;
    whole.rim_margin_m = -1.0;
    Result<PersonalizeResult> dropped = Personalize(Generic(), points, PersonalizeOptions{});
    Result<PersonalizeResult> kept = Personalize(Generic(), points, whole);
    ASSERT_TRUE(dropped.ok()) << dropped.message();
    ASSERT_TRUE(kept.ok()) << kept.message();
    // Where b0's vertices are against the same vertices of the truth (one topology), camera frame,
    // over the lower face the camera sees: sliding along the surface counts, as it moves what the
    // transferred expressions move.
    const HeadFrame head = FindHeadFrame(truth);
    auto vertex_error = [&](const PersonalFace& face) {
      double sum = 0.0;
      int n = 0;
      for (int v = 0; v < truth.neutral.vertex_count(); ++v) {
        const Eigen::Vector3f h = head.model_from_head.inverse() * truth.neutral.positions[v];
        if (truth.parts[v] == VertexPart::kMouthInterior || truth.neutral.normals[v].z() < 0.5f ||
            h.y() > head.rim_up_m - 0.01f || h.y() < -0.05f || std::abs(h.x()) > 0.04f)
          continue;
        sum += (face.camera_from_model * face.model.neutral.positions[v] -
                camera.CameraFromModel() * truth.neutral.positions[v])
                   .norm();
        ++n;
      }
      EXPECT_GT(n, 200);
      return sum / std::max(n, 1);
    };
    std::printf(
        "person %d through the headset: %d of %zu depth points above the rim; b0's vertices %.2f "
        "mm "
        "off, residual %.3f mm (noise %.3f); keeping them: %.2f mm off, %.3f mm\n",
        static_cast<int>(person), dropped->above_rim_points, points.size(),
        1000 * vertex_error(dropped->face), 1000 * dropped->neutral_residual_m, 1000 * noise,
        1000 * vertex_error(kept->face), 1000 * kept->neutral_residual_m);
    // The rim is found in the depth where the camera put the headset's underside (its nominal rim
    // above this person's mouth, whatever the seat), not where the generic face would have it.
    ASSERT_TRUE(dropped->rim_from_depth);
    EXPECT_NEAR(dropped->rim_y_m, -head.rim_up_m, 0.001);
    EXPECT_GT(dropped->above_rim_points, static_cast<int>(points.size() / 10));
    EXPECT_EQ(kept->above_rim_points, 0);
    // That rim is stored in the personal model, the one decision render and track use from now on
    // (FindHeadFrame honours it); b0's own nose would put it elsewhere. Keeping the headset's
    // depth, nothing is decided.
    const float stored = dropped->face.model.headset_rim_up_m;
    EXPECT_FLOAT_EQ(stored, static_cast<float>(-dropped->rim_y_m));
    EXPECT_NEAR(stored, head.rim_up_m, 0.001);
    EXPECT_FLOAT_EQ(FindHeadFrame(dropped->face.model).rim_up_m, stored);
    SyntheticCameraOptions again = o;
    EXPECT_FLOAT_EQ(SyntheticCamera(dropped->face.model, again).head_frame().rim_up_m, stored);
    FaceModel undecided = dropped->face.model;
    undecided.headset_rim_up_m = std::numeric_limits<float>::quiet_NaN();
    std::printf(
        "person %d: rim stored %.1f mm above the mouth, b0's nose would put it at %.1f mm\n",
        static_cast<int>(person), 1000 * stored, 1000 * FindHeadFrame(undecided).rim_up_m);
    EXPECT_TRUE(std::isnan(kept->face.model.headset_rim_up_m));
    const auto path = std::filesystem::temp_directory_path() /
                      ("facecast_rim_" + std::to_string(::getpid()) + ".model");
    ASSERT_TRUE(SavePersonalFace(dropped->face, path).ok());
    Result<PersonalFace> back = LoadPersonalFace(path);
    std::filesystem::remove(path);
    ASSERT_TRUE(back.ok()) << back.message();
    EXPECT_EQ(back->model.headset_rim_up_m, stored) << "FACE.model carries it";
    EXPECT_LT(vertex_error(dropped->face), 1.0e-3);
    EXPECT_GT(vertex_error(kept->face), 2.0 * vertex_error(dropped->face));
    EXPECT_LT(dropped->neutral_residual_m, 1.2 * noise);
    EXPECT_GT(kept->neutral_residual_m, 1.3 * dropped->neutral_residual_m);
  }
}

// Without a headset body in view there is no rim to find, and nothing is dropped.
TEST(Personalize, NoHeadsetNoRim) {
  const FaceModel truth = MakeAvatar(Generic(), 7);
  SyntheticCamera camera(truth, SyntheticCameraOptions{});
  std::vector<RgbdFrame> frames(3);
  for (int f = 0; f < 3; ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  const auto points = DepthPoints(frames, camera.intrinsics());
  EXPECT_FALSE(HeadsetRimFromDepth(points).has_value());
  EXPECT_FALSE(HeadsetRimFromDepth({}).has_value());
}

TEST(Personalize, RefinementOptionsAreChecked) {
  PersonalizeOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.refine.rounds = -1;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("refine rounds"), std::string::npos) << why;
  o.refine.rounds = 3;
  o.refine.smoothness_last = 0.0;
  EXPECT_FALSE(o.IsValid(&why));
  PersonalizeOptions scaled;
  scaled.scale_prior_sd = 0.0;
  EXPECT_FALSE(scaled.IsValid(&why));
  EXPECT_NE(why.find("scale_prior_sd"), std::string::npos) << why;
  PersonalizeOptions boxed;
  boxed.identity_limit_sd = -1.0;
  EXPECT_FALSE(boxed.IsValid(&why));
  EXPECT_NE(why.find("identity_limit_sd"), std::string::npos) << why;
  o.refine.smoothness_last = 1.0;
  o.refine.lip_deadband_px = -1.0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("lip_deadband_px"), std::string::npos) << why;
}

}  // namespace
}  // namespace facecast::capture::face
