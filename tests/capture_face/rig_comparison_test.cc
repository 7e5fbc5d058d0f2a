// The rig comparison (rig_comparison.h): on a rig of known relation to the generated model it
// measures what it should; on the real facecap heads it prints the per-channel table and checks
// what personalisation must get right (b0 on the rig's surface, the jaw opening the same way).
#include "facecast/capture/face/rig_comparison.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/synthetic_camera.h"

namespace facecast::capture::face {
namespace {

TEST(RigComparison, OurOwnAvatarAgreesAndADoubledRigIsTwiceAsLarge) {
  // Avatar 7 with the generic expressions transferred onto it: what personalisation rebuilds.
  FaceModel rig = MakeAvatar(Generic(), 7, /*transfer_expressions=*/true);
  rig.identity.clear();
  Result<RigComparison> same = CompareWithRig(Generic(), rig, RigComparisonOptions{});
  ASSERT_TRUE(same.ok()) << same.message();
  std::printf("own avatar 7:\n%s", FormatRigComparison(*same).c_str());
  ASSERT_EQ(same->channels.size(), static_cast<std::size_t>(kLowerChannelCount));
  EXPECT_GT(same->vertices, 1000);
  EXPECT_LT(same->neutral_error_rms_m, 0.0005);
  // What is left is personalisation error and the lip line, where a few vertices of one lip find
  // their partner on the other: small against what real rigs give (error/rig 0.82-0.86).
  double mean_ratio = 0.0;
  for (const ChannelComparison& c : same->channels) {
    EXPECT_LT(c.error_rms_m, 0.45 * c.rig_rms_m) << kChannels[c.channel].name;
    EXPECT_GT(c.cosine, 0.9) << kChannels[c.channel].name;
    EXPECT_NEAR(c.ours_rms_m, c.rig_rms_m, 0.2 * c.rig_rms_m) << kChannels[c.channel].name;
    mean_ratio += c.error_rms_m / c.rig_rms_m / kLowerChannelCount;
  }
  EXPECT_LT(mean_ratio, 0.2);
  // The same rig with every target doubled: the error is about as large as ours and points away.
  for (auto& e : rig.expressions) {
    for (auto& d : e) d *= 2.0f;
  }
  Result<RigComparison> doubled = CompareWithRig(Generic(), rig, RigComparisonOptions{});
  ASSERT_TRUE(doubled.ok()) << doubled.message();
  const int jaw = *ChannelIndex("jawOpen") - kFirstLowerChannel;
  const ChannelComparison& j = doubled->channels[jaw];
  EXPECT_NEAR(j.rig_rms_m, 2.0 * same->channels[jaw].rig_rms_m, 0.05 * j.rig_rms_m);
  EXPECT_NEAR(j.error_rms_m / j.rig_rms_m, 0.5, 0.15);
  EXPECT_GT(j.cosine, 0.95);
}

// CompareModelWithRig on known truth: a model against itself agrees exactly; against a copy whose
// mouthSmileLeft is halved, ours is half the rig's (whole and along the normals) with cosine 1.
// (Not jawOpen: at the lip line the partners are chosen by their jawOpen motion.)
TEST(RigComparison, AModelAgainstItselfAndAgainstAHalvedCopy) {
  FaceModel rig = MakeAvatar(Generic(), 7, /*transfer_expressions=*/true);
  rig.identity.clear();
  SyntheticCamera camera(rig, SyntheticCameraOptions{});
  const Eigen::Isometry3d pose = camera.CameraFromModel().cast<double>();
  Result<RigComparison> same =
      CompareModelWithRig(rig, pose, rig, pose, camera.intrinsics(), RigComparisonOptions{});
  ASSERT_TRUE(same.ok()) << same.message();
  EXPECT_GT(same->vertices, 1000);
  EXPECT_LT(same->neutral_error_rms_m, 1e-6);
  for (const ChannelComparison& c : same->channels) {
    ASSERT_GT(c.rig_rms_m, 0.0) << kChannels[c.channel].name;
    EXPECT_LT(c.error_rms_m, 1e-3 * c.rig_rms_m) << kChannels[c.channel].name;
    EXPECT_LT(c.normal_error_rms_m, 1e-3 * c.rig_rms_m) << kChannels[c.channel].name;
    EXPECT_NEAR(c.cosine, 1.0, 1e-6) << kChannels[c.channel].name;
    EXPECT_LE(c.normal_rig_rms_m, c.rig_rms_m + 1e-12);
  }
  FaceModel half = rig;
  const int smile = *ChannelIndex("mouthSmileLeft");
  for (Eigen::Vector3f& d : half.expressions[smile]) d *= 0.5f;
  Result<RigComparison> r =
      CompareModelWithRig(half, pose, rig, pose, camera.intrinsics(), RigComparisonOptions{});
  ASSERT_TRUE(r.ok()) << r.message();
  const ChannelComparison& j = r->channels[smile - kFirstLowerChannel];
  EXPECT_NEAR(j.ours_rms_m, 0.5 * j.rig_rms_m, 1e-3 * j.rig_rms_m);
  EXPECT_NEAR(j.normal_ours_rms_m, 0.5 * j.normal_rig_rms_m, 1e-3 * j.normal_rig_rms_m);
  EXPECT_NEAR(j.normal_error_rms_m, 0.5 * j.normal_rig_rms_m, 1e-3 * j.normal_rig_rms_m);
  EXPECT_NEAR(j.cosine, 1.0, 1e-6);
}

// CarryRigTargets on known truth: a copy of the rig whose mouthSmileLeft is halved and another
// pose (the same wearing seen from a model frame turned 90 degrees) gets the rig's own target back
// at every compared vertex, in its own frame; comparing it again then agrees exactly.
TEST(RigComparison, CarryRigTargetsPutsTheRigsOwnTargetsOnAModel) {
  FaceModel rig = MakeAvatar(Generic(), 7, /*transfer_expressions=*/true);
  rig.identity.clear();
  SyntheticCamera camera(rig, SyntheticCameraOptions{});
  const Eigen::Isometry3d pose = camera.CameraFromModel().cast<double>();
  FaceModel ours = rig;
  const int smile = *ChannelIndex("mouthSmileLeft");
  for (Eigen::Vector3f& d : ours.expressions[smile]) d *= 0.5f;
  // The same face in a frame turned by `turn`: camera_from_ours = pose * turn^-1.
  const Eigen::Matrix3f turn = Eigen::AngleAxisf(1.5708f, Eigen::Vector3f::UnitY()).matrix();
  for (Eigen::Vector3f& p : ours.neutral.positions) p = turn * p;
  for (Eigen::Vector3f& n : ours.neutral.normals) n = turn * n;
  for (int c = 0; c < kChannelCount; ++c)
    for (Eigen::Vector3f& d : ours.expressions[c]) d = turn * d;
  Eigen::Isometry3d ours_pose = pose;
  ours_pose.linear() = pose.linear() * turn.cast<double>().transpose();
  int carried = 0;
  Result<FaceModel> oracle = CarryRigTargets(ours, ours_pose, rig, pose, camera.intrinsics(),
                                             RigComparisonOptions{}, &carried);
  ASSERT_TRUE(oracle.ok()) << oracle.message();
  EXPECT_GT(carried, 1000);
  Result<RigComparison> before =
      CompareModelWithRig(ours, ours_pose, rig, pose, camera.intrinsics(), RigComparisonOptions{});
  Result<RigComparison> after = CompareModelWithRig(*oracle, ours_pose, rig, pose,
                                                    camera.intrinsics(), RigComparisonOptions{});
  ASSERT_TRUE(before.ok() && after.ok());
  EXPECT_EQ(after->vertices, carried);
  const ChannelComparison& b = before->channels[smile - kFirstLowerChannel];
  EXPECT_NEAR(b.error_rms_m, 0.5 * b.rig_rms_m, 1e-3 * b.rig_rms_m);
  for (const ChannelComparison& c : after->channels)
    EXPECT_LT(c.error_rms_m, 1e-4 * c.rig_rms_m) << kChannels[c.channel].name;
  // Vertex by vertex, in ours' frame: the turned rig's own displacement.
  double err = 0.0, ref = 0.0;
  for (std::size_t v = 0; v < rig.expressions[smile].size(); ++v) {
    err += (oracle->expressions[smile][v] - turn * rig.expressions[smile][v]).squaredNorm();
    ref += rig.expressions[smile][v].squaredNorm();
  }
  EXPECT_LT(std::sqrt(err / ref), 0.5);  // Unseen vertices keep ours' half.
}

TEST(RigComparison, RealFacecapHeads) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  if (ref == nullptr) GTEST_SKIP() << "FACECAST_ASSETS_REF not set";
  const std::filesystem::path dir = std::filesystem::path(ref) / "gltf/facecap";
  for (const char* head : {"facecap_plain.glb", "facecap_head_generic_mit.glb"}) {
    if (!std::filesystem::exists(dir / head)) GTEST_SKIP() << (dir / head) << " not available";
    Result<FaceModel> rig = LoadFaceModelAny(dir / head);
    ASSERT_TRUE(rig.ok()) << rig.message();
    RigComparisonOptions unrefined;
    unrefined.personalize.refine.rounds = 0;
    Result<RigComparison> before = CompareWithRig(Generic(), *rig, unrefined);
    Result<RigComparison> r = CompareWithRig(Generic(), *rig, RigComparisonOptions{});
    ASSERT_TRUE(before.ok()) << before.message();
    ASSERT_TRUE(r.ok()) << r.message();
    std::printf("%s (identity fit only: b0 %.3f mm from the rig's neutral)\n%s", head,
                1000 * before->neutral_error_rms_m, FormatRigComparison(*r).c_str());
    EXPECT_GT(r->vertices, 1000);
    // The refinement puts b0 on the real face (the identity model alone does not).
    EXPECT_LT(r->neutral_error_rms_m, 0.8e-3);
    EXPECT_LT(r->neutral_error_rms_m, 0.6 * before->neutral_error_rms_m);
    const ChannelComparison& jaw = r->channels[*ChannelIndex("jawOpen") - kFirstLowerChannel];
    EXPECT_TRUE(jaw.rig_has);
    EXPECT_GT(jaw.cosine, 0.9);
    EXPECT_LT(jaw.error_rms_m, 0.45 * jaw.rig_rms_m);
    // The generic expressions, transferred, agree with ARKit's in shape and
    // magnitude on every lower channel. Before the generator's fields were rebuilt from ARKit's
    // definitions they did not (mean error/rig 0.82 / 0.86, cosine 0.54 / 0.47, mouthPress
    // pointing the other way); the bounds are what they give now, with a margin. The larger
    // head (generic_mit, 1.27x facecap_plain) reads worse: the transferred motions do not grow
    // with the head (see capture/face/README.md).
    const bool larger = std::string(head).find("mit") != std::string::npos;
    double mean_ratio = 0.0, mean_cosine = 0.0;
    for (const ChannelComparison& c : r->channels) {
      SCOPED_TRACE(std::string(kChannels[c.channel].name));
      EXPECT_TRUE(c.rig_has);
      EXPECT_GT(c.cosine, 0.5);
      EXPECT_LT(c.error_rms_m, 0.85 * c.rig_rms_m);
      EXPECT_GT(c.ours_rms_m, 0.35 * c.rig_rms_m);
      EXPECT_LT(c.ours_rms_m, 1.3 * c.rig_rms_m);
      mean_ratio += c.error_rms_m / c.rig_rms_m / kLowerChannelCount;
      mean_cosine += c.cosine / kLowerChannelCount;
    }
    EXPECT_LT(mean_ratio, larger ? 0.72 : 0.58);
    EXPECT_GT(mean_cosine, larger ? 0.74 : 0.80);
  }
}

}  // namespace
}  // namespace facecast::capture::face
