// The personalised mouth where the real one is (issue 9 points 1 and 3): the refinement's lip-line
// term (PersonalizeOptions::lips, RefineNeutral with LipLineTargets) on known truth, and
// personalisation from 10 neutral frames through the headset with and without it, b0's lip
// landmark vertices against the person's own (lip_line_measure.h): our own held-out person 31337
// (truth by construction, the same mesh) and both real facecap heads (../shared/assets-ref;
// skipped without it, the truth there the head's own FindLipLandmarks points).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>

#include "face_test_util.h"
#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/lip_landmarks.h"
#include "facecast/capture/face/lip_regressor.h"
#include "lip_line_measure.h"

namespace facecast::capture::face::lip_line_test {
namespace {

namespace fs = std::filesystem;

Eigen::Vector2f Pixel(const CameraIntrinsics& k, const Eigen::Vector3f& p) {
  return {static_cast<float>(k.fx * p.x() / p.z() + k.cx),
          static_cast<float>(k.fy * p.y() / p.z() + k.cy)};
}

// Known truth: b0 is the person's exact neutral at its exact pose, the depth agrees with it, and
// the lips are said to be 4 px lower in the image than b0's landmarks project (a mouth depth
// cannot place). The landmark vertices go to within the deadband of their targets, the whole
// mouth with them (the lip line's other vertices follow), and the face away from the mouth stays
// where depth alone puts it.
TEST(LipLineFit, TheRefinementPutsTheLipLineWhereTheImageSays) {
  const FaceModel person = OurPerson31337();
  SyntheticCamera camera(person, SyntheticCameraOptions{});
  std::vector<RgbdFrame> frames(5);
  for (std::size_t f = 0; f < frames.size(); ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  const CameraIntrinsics k = camera.intrinsics();
  const Eigen::Isometry3f pose = camera.CameraFromModel();
  const Eigen::Isometry3d model_from_camera = pose.inverse().cast<double>();
  const std::vector<Eigen::Vector3d> points = DepthPoints(frames, k);
  constexpr float kShiftPx = 4.0f;
  LipLineTargets lips;
  lips.k = k;
  for (std::int32_t l : person.landmarks)
    lips.pixels.push_back(Pixel(k, pose * person.neutral.positions[l]) +
                          Eigen::Vector2f(0.0f, kShiftPx));
  const RefineOptions options;
  const NeutralRefinement depth_only =
      RefineNeutral(person, person.neutral.positions, model_from_camera, points, options);
  const NeutralRefinement refined =
      RefineNeutral(person, person.neutral.positions, model_from_camera, points, options, &lips);
  // The same with the lips where b0's landmarks already are (within the deadband: no pull).
  LipLineTargets here = lips;
  for (Eigen::Vector2f& p : here.pixels) p.y() -= kShiftPx;
  const NeutralRefinement unpulled =
      RefineNeutral(person, person.neutral.positions, model_from_camera, points, options, &here);
  auto mean_px = [&](const std::vector<Eigen::Vector3f>& positions, const LipLineTargets& targets) {
    double sum = 0.0;
    for (std::size_t j = 0; j < person.landmarks.size(); ++j)
      sum += (Pixel(k, pose * positions[person.landmarks[j]]) - targets.pixels[j]).norm();
    return sum / person.landmarks.size();
  };
  // The lip line's vertices that are not landmarks, and the face 30 mm or more from the mouth.
  const std::vector<Eigen::Vector3f>& x0 = person.neutral.positions;
  const Eigen::Vector3f mouth = MouthCentre(person);
  // The stiff anchor's ramp starts at the mouth's half-width (RefineOptions::lip_anchor).
  const float half_width = 0.5f * (x0[person.landmarks[0]] - x0[person.landmarks[1]]).norm();
  double line_dy = 0.0, landmark_dy = 0.0, far_moved = 0.0, unseen_moved = 0.0;
  int line = 0;
  // The lip line: the generated face's closed slit, vertex pairs at one point.
  const std::vector<Eigen::Vector3f>& x = person.neutral.positions;
  std::vector<int> near;
  for (int v = 0; v < person.neutral.vertex_count(); ++v)
    if ((x[v] - mouth).norm() < 0.035f) near.push_back(v);
  for (int v : near) {
    const Eigen::Vector3f d = pose.linear() * (refined.positions[v] - unpulled.positions[v]);
    const bool landmark =
        std::find(person.landmarks.begin(), person.landmarks.end(), v) != person.landmarks.end();
    const bool twin = std::any_of(near.begin(), near.end(),
                                  [&](int u) { return u != v && (x[u] - x[v]).norm() < 1e-5f; });
    if (twin && !landmark) line_dy += d.y(), ++line;
    if (landmark) landmark_dy += d.y() / person.landmarks.size();
  }
  for (int v = 0; v < person.neutral.vertex_count(); ++v) {
    const Eigen::Vector3f d = refined.positions[v] - unpulled.positions[v];
    if ((x[v] - mouth).norm() < 2.0f * half_width || person.parts[v] == VertexPart::kMouthInterior)
      continue;
    // Seen: the depth at its pixel is the vertex's (within 2 mm).
    const Eigen::Vector3f p = pose * x[v];
    const Eigen::Vector2f px = Pixel(k, p);
    const int u = static_cast<int>(std::lround(px.x())), w = static_cast<int>(std::lround(px.y()));
    bool seen = false;
    if (u >= 0 && w >= 0 && u < k.width && w < k.height) {
      const std::uint16_t z = frames[0].depth.at<std::uint16_t>(w, u);
      seen = z > 0 && std::abs(z * k.depth_unit_m - p.z()) < 0.002;
    }
    double& moved = seen ? far_moved : unseen_moved;
    moved = std::max(moved, static_cast<double>(d.norm()));
  }
  line_dy /= std::max(line, 1);
  std::printf(
      "lip line term, lips %.0f px lower: landmarks %.2f px from them with depth alone, %.2f px "
      "with the term (reported %.2f -> %.2f); the landmarks moved %.2f mm down, the lip line's "
      "other %d vertices %.2f mm; the face the camera sees %.0f mm from the mouth at most %.3f mm "
      "(unseen: %.3f mm), all against the same refinement without the pull; residual %.3f -> %.3f "
      "mm\n",
      kShiftPx, mean_px(depth_only.positions, lips), mean_px(refined.positions, lips),
      refined.lip_before_px, refined.lip_after_px, 1000 * landmark_dy, line, 1000 * line_dy,
      2000 * half_width, 1000 * far_moved, 1000 * unseen_moved, 1000 * depth_only.rmse_after_m,
      1000 * refined.rmse_after_m);
  EXPECT_GT(mean_px(depth_only.positions, lips), kShiftPx - 0.5);  // Depth alone leaves them.
  EXPECT_LT(mean_px(refined.positions, lips), 1.0 + 0.5);          // The deadband, and a margin.
  EXPECT_NEAR(refined.lip_before_px, kShiftPx, 0.1);
  EXPECT_LT(mean_px(unpulled.positions, here), 1.0);
  EXPECT_NEAR(refined.lip_after_px, mean_px(refined.positions, lips), 1e-3);
  EXPECT_GT(line, 10);
  EXPECT_GT(landmark_dy, 0.5e-3);           // Camera y is down.
  EXPECT_GT(line_dy, 0.4 * landmark_dy);    // The mouth moved with them.
  EXPECT_LT(far_moved, 0.5 * landmark_dy);  // Beyond the mouth less (measured 0.62 of 1.56 mm).
  EXPECT_LT(refined.rmse_after_m, depth_only.rmse_after_m + 0.05e-3);
}

struct Measured {
  LipLineOffset depth_only, with_lips;
  PersonalizeResult plain, lips;
  bool ok = false;
};

// `truth_points`: the person's 18 landmark points in its model frame.
Measured MeasurePerson(const FaceModel& person, const std::vector<Eigen::Vector3f>& truth_points,
                       std::uint64_t seed, const std::string& what) {
  Measured out;
  SyntheticCamera camera(person, Headset(seed));
  std::vector<RgbdFrame> frames(10);
  for (std::size_t f = 0; f < frames.size(); ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  std::vector<Eigen::Vector3f> truth;
  for (const Eigen::Vector3f& p : truth_points) truth.push_back(camera.CameraFromModel() * p);
  const std::vector<Eigen::Vector3d> points = DepthPoints(frames, camera.intrinsics());
  Result<PersonalizeResult> plain = Personalize(Generic(), points, PersonalizeOptions{});
  EXPECT_TRUE(plain.ok()) << plain.message();
  if (!plain.ok()) return out;
  const fs::path sdm = fs::path(FACECAST_TEST_SOURCE_DIR) / "assets/face/facecast_lips.sdm";
  Result<std::unique_ptr<LipRegressor>> regressor = LipRegressor::Load(sdm);
  EXPECT_TRUE(regressor.ok()) << regressor.message();
  if (!regressor.ok()) return out;
  PersonalizeOptions options;
  options.lips.regressor = regressor->get();
  options.lips.frames = &frames;
  options.lips.k = camera.intrinsics();
  Result<PersonalizeResult> lips = Personalize(Generic(), points, options);
  EXPECT_TRUE(lips.ok()) << lips.message();
  if (!lips.ok()) return out;
  out.depth_only = MeasureLipLineOffset(plain->face, truth, camera.intrinsics());
  out.with_lips = MeasureLipLineOffset(lips->face, truth, camera.intrinsics());
  PrintLipLineOffset((what + ", depth alone").c_str(), out.depth_only);
  PrintLipLineOffset((what + ", with the lip line").c_str(), out.with_lips);
  std::printf(
      "%s: lips found in %d frames; b0's landmarks %.2f -> %.2f px from them; neutral residual "
      "%.3f -> %.3f mm\n",
      what.c_str(), lips->lip_frames, lips->lip_before_px, lips->lip_after_px,
      1000 * plain->neutral_residual_m, 1000 * lips->neutral_residual_m);
  out.plain = std::move(*plain);
  out.lips = std::move(*lips);
  out.ok = true;
  return out;
}

// Our own person: depth alone already puts the mouth there (0.17 mm: the identity model and the
// refinement reach a generated face's lips); the lip line keeps it there within the regressor's
// own error (0.35 mm measured, its lips 0.5-0.9 px from the truth).
TEST(LipLineFit, OurPersonsMouthStaysWhereTheirsIs) {
  const FaceModel person = OurPerson31337();
  std::vector<Eigen::Vector3f> truth;
  for (std::int32_t l : person.landmarks) truth.push_back(person.neutral.positions[l]);
  const Measured m = MeasurePerson(person, truth, 7, "our person 31337");
  ASSERT_TRUE(m.ok);
  EXPECT_LT(m.depth_only.mouth_mm, 0.5e0);
  EXPECT_LT(m.with_lips.mouth_mm, 0.6);
  EXPECT_LT(m.with_lips.mouth_px, 1.2);
  EXPECT_GE(m.lips.lip_frames, 8);
  EXPECT_LT(m.lips.neutral_residual_m, m.plain.neutral_residual_m + 0.02e-3);
}

// The real heads: depth alone leaves b0's corners and lip line 5.61 / 6.29 mm (plain / mit) from
// the real ones, 6.4 px in the image, mostly in front of them (-4.8 / -5.7 mm in depth) and above
// (2.9 / 2.6 mm); with the lip line 2.29 / 3.56 mm and 2.3 / 2.7 px (what is left is the
// regressor's own error on real lips, and the depth at the pixels it gives), the residual against
// the depth unchanged (0.278 -> 0.276, 0.285 -> 0.294 mm).
void CheckRealHead(const char* file, std::uint64_t seed) {
  if (!HaveAssets(file, "facial.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  ASSERT_TRUE(rig.ok()) << rig.message();
  Result<LipLandmarks> found = FindLipLandmarks(*rig);
  ASSERT_TRUE(found.ok()) << found.message();
  const Measured m = MeasurePerson(*rig, found->points, seed, file);
  ASSERT_TRUE(m.ok);
  EXPECT_GT(m.depth_only.mouth_mm, 5.0) << "the offset to fix";
  EXPECT_LT(m.with_lips.mouth_mm, 4.5);
  EXPECT_LT(m.with_lips.mouth_mm, 0.7 * m.depth_only.mouth_mm);
  EXPECT_LT(m.with_lips.mouth_px, 3.5);
  EXPECT_LT(m.with_lips.mouth_px, 0.6 * m.depth_only.mouth_px);
  EXPECT_GE(m.lips.lip_frames, 8);
  EXPECT_LT(m.lips.lip_after_px, 1.5);
  EXPECT_LT(m.lips.neutral_residual_m, m.plain.neutral_residual_m + 0.05e-3);
}

TEST(LipLineFit, FacecapPlainsMouthGoesWhereTheRealOneIs) { CheckRealHead("facecap_plain.glb", 5); }
TEST(LipLineFit, FacecapGenericMitsMouthGoesWhereTheRealOneIs) {
  CheckRealHead("facecap_head_generic_mit.glb", 15);
}

}  // namespace
}  // namespace facecast::capture::face::lip_line_test
