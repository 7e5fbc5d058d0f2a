// The rig comparison (rig_comparison.h): on a rig of known relation to the generated model it
// measures what it should; on the real facecap heads it prints the per-channel table and checks
// what personalisation must get right (b0 on the rig's surface, the jaw opening the same way).
#include "facecast/capture/face/rig_comparison.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/head_frame.h"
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
    EXPECT_NEAR(c.best_scale, 1.0, 1e-6) << kChannels[c.channel].name;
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
  // All of that error is magnitude: twice ours is the rig's, and nothing is left after it.
  EXPECT_NEAR(j.best_scale, 2.0, 1e-3);
  EXPECT_LT(j.scaled_error_rms_m, 1e-3 * j.rig_rms_m);
  // A turned target (mouthSmileLeft replaced by mouthSmileRight's) is shape: no factor fixes it.
  FaceModel other = rig;
  other.expressions[smile] = rig.expressions[*ChannelIndex("mouthSmileRight")];
  Result<RigComparison> turned =
      CompareModelWithRig(other, pose, rig, pose, camera.intrinsics(), RigComparisonOptions{});
  ASSERT_TRUE(turned.ok()) << turned.message();
  const ChannelComparison& t = turned->channels[smile - kFirstLowerChannel];
  EXPECT_NEAR(t.scaled_error_rms_m / t.rig_rms_m, std::sqrt(1.0 - t.cosine * t.cosine), 1e-6);
  EXPECT_GT(t.scaled_error_rms_m, 0.5 * t.rig_rms_m);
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

// `m` made `s` times larger about its model origin: neutral, targets and rim.
FaceModel ScaledCopy(FaceModel m, float s) {
  for (Eigen::Vector3f& p : m.neutral.positions) p *= s;
  for (auto& e : m.expressions)
    for (Eigen::Vector3f& d : e) d *= s;
  if (std::isfinite(m.headset_rim_up_m)) m.headset_rim_up_m *= s;
  return m;
}

// jawOpen as a rigid motion (Kabsch) of the vertices it moves by at least 0.6 of its largest
// displacement: the distance of its rotation axis from the mouth centre (MouthCentre), metres. How
// far the chin swings is that distance times the angle, so it is what a transfer must scale.
double JawHingeDistance(const FaceModel& m) {
  const int jaw = *ChannelIndex("jawOpen");
  float most = 0.0f;
  for (const Eigen::Vector3f& d : m.expressions[jaw]) most = std::max(most, d.norm());
  std::vector<int> moved;
  for (int v = 0; v < m.neutral.vertex_count(); ++v)
    if (m.expressions[jaw][v].norm() >= 0.6f * most) moved.push_back(v);
  Eigen::Matrix3Xd from(3, moved.size()), to(3, moved.size());
  for (std::size_t i = 0; i < moved.size(); ++i) {
    from.col(i) = m.neutral.positions[moved[i]].cast<double>();
    to.col(i) = (m.neutral.positions[moved[i]] + m.expressions[jaw][moved[i]]).cast<double>();
  }
  const Eigen::Matrix4d t = Eigen::umeyama(from, to, false);
  const Eigen::Matrix3d r = t.topLeftCorner<3, 3>();
  // A point h of the axis: (I - R) h = translation (least squares; I - R is singular along it).
  const Eigen::Vector3d h = (Eigen::Matrix3d::Identity() - r)
                                .completeOrthogonalDecomposition()
                                .solve(Eigen::Vector3d(t.topRightCorner<3, 1>()));
  const Eigen::Vector3d axis = Eigen::AngleAxisd(r).axis();
  const Eigen::Vector3d d = MouthCentre(m).cast<double>() - h;
  return (d - axis.dot(d) * axis).norm();
}

// The scale of the best similarity (Umeyama) taking `from` to `to`, vertex by vertex.
double SimilarityScale(const std::vector<Eigen::Vector3f>& from,
                       const std::vector<Eigen::Vector3f>& to) {
  Eigen::Matrix3Xd a(3, from.size()), b(3, to.size());
  for (std::size_t v = 0; v < from.size(); ++v) {
    a.col(v) = from[v].cast<double>();
    b.col(v) = to[v].cast<double>();
  }
  return std::cbrt(Eigen::umeyama(a, b, true).topLeftCorner<3, 3>().determinant());
}

// Over the 20 channels: the smallest and largest ours/rig RMS, and the means of error/rig and of
// the cosine.
struct ChannelSpread {
  double lo = 9.0, hi = 0.0, error_ratio = 0.0, cosine = 0.0;
};
ChannelSpread Spread(const RigComparison& r) {
  ChannelSpread s;
  for (const ChannelComparison& c : r.channels) {
    s.lo = std::min(s.lo, c.ours_rms_m / c.rig_rms_m);
    s.hi = std::max(s.hi, c.ours_rms_m / c.rig_rms_m);
    s.error_ratio += c.error_rms_m / c.rig_rms_m / kLowerChannelCount;
    s.cosine += c.cosine / kLowerChannelCount;
  }
  return s;
}

// Our avatar 7 made 0.85x and 1.27x larger (1.27: facecap_head_generic_mit against facecap_plain)
// through compare-rig's path: the transfer must grow with the head. Known truth: b0 is the scaled
// avatar vertex for vertex, its targets the scaled avatar's. Measured (Debian 12, this build),
// without the scale / with it: b0 against the truth's similarity scale 1.046 / 0.992 (0.85) and
// 0.940 / 1.002 (1.27) over all vertices, 1.00 over the seen ones; ours/rig 0.97-1.01 / 0.97-1.02
// on every channel; the jaw's hinge within 1 % of the truth's (108.1 and 161.5 mm from the mouth
// centre). So on our own faces the size components follow the head without a scale (at 0.85:
// -2.25 -2.28 -2.08 sd, at 1.27: 3.8 6.1 3.0 sd for width, lower face, depth), and with one they
// stay at the unscaled avatar's and the scale carries the size: 0.836 / 1.023 / 1.292 (ratios
// 0.817 and 1.263).
TEST(RigComparison, OurAvatarScaledByAKnownFactorTransfersAtThatScale) {
  FaceModel avatar = MakeAvatar(Generic(), 7, /*transfer_expressions=*/true);
  avatar.identity.clear();
  const double truth_hinge = JawHingeDistance(avatar);
  double base_scale = 0.0;
  for (bool fit_scale : {false, true}) {
    RigComparisonOptions options;
    options.personalize.fit_scale = fit_scale;
    for (float s : {1.0f, 0.85f, 1.27f}) {
      SCOPED_TRACE("scale " + std::to_string(s) + (fit_scale ? ", fitted" : ", not fitted"));
      const FaceModel rig = ScaledCopy(avatar, s);
      Result<RigComparison> r = CompareWithRig(Generic(), rig, options);
      ASSERT_TRUE(r.ok()) << r.message();
      const double b0_scale =
          SimilarityScale(rig.neutral.positions, r->personal.model.neutral.positions);
      const double hinge = JawHingeDistance(r->personal.model);
      const auto [lo, hi, mean_ratio, cosine] = Spread(*r);
      std::printf(
          "avatar 7 x %.2f, scale %s: fitted %.4f; b0 vs truth similarity %.3f; ours/rig "
          "%.3f-%.3f, error/rig %.3f; jaw hinge %.1f mm (truth %.1f)\n",
          s, fit_scale ? "fitted" : "not fitted", r->fitted_scale, b0_scale, lo, hi, mean_ratio,
          1000 * hinge, 1000 * s * truth_hinge);
      EXPECT_NEAR(b0_scale, 1.0, fit_scale ? 0.02 : 0.07);
      EXPECT_GT(lo, 0.94);
      EXPECT_LT(hi, 1.06);
      EXPECT_LT(mean_ratio, 0.06);
      EXPECT_NEAR(hinge, s * truth_hinge, 0.02 * s * truth_hinge);
      if (!fit_scale) {
        EXPECT_EQ(r->fitted_scale, 1.0);
      } else if (s == 1.0f) {
        base_scale = r->fitted_scale;
      } else {
        EXPECT_NEAR(r->fitted_scale / base_scale, s, 0.05 * s);
      }
    }
  }
}

// identity_limit_sd on known truth: avatar 7 made 1.27x larger needs its lower-face coefficient at
// 6.1 sd without a scale (above); held within 4 sd, that coefficient sits on the bound, none is
// beyond it, and the fit still lays b0 on the face (the refinement takes the rest).
TEST(RigComparison, TheIdentityLimitHoldsEveryCoefficient) {
  FaceModel avatar = MakeAvatar(Generic(), 7, /*transfer_expressions=*/true);
  avatar.identity.clear();
  RigComparisonOptions options;
  options.personalize.identity_limit_sd = 4.0;
  Result<RigComparison> r = CompareWithRig(Generic(), ScaledCopy(avatar, 1.27f), options);
  ASSERT_TRUE(r.ok()) << r.message();
  double largest = 0.0;
  for (double a : r->personal.identity) largest = std::max(largest, std::abs(a));
  EXPECT_LE(largest, 4.0 + 1e-9);
  EXPECT_GE(largest, 4.0 - 1e-6);
  EXPECT_LT(r->neutral_error_rms_m, 0.001);
}

TEST(RigComparison, RealFacecapHeads) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  if (ref == nullptr) GTEST_SKIP() << "FACECAST_ASSETS_REF not set";
  const std::filesystem::path dir = std::filesystem::path(ref) / "gltf/facecap";
  double hinge[2] = {0.0, 0.0};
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
    // Where the magnitude goes (the README's figures): the rig's jaw hinge against b0's, and
    // b0's mouth centre against the rig's, camera frame (y down, z away from the camera).
    SyntheticCameraOptions camera_options;
    camera_options.seed = RigComparisonOptions{}.seed;
    const SyntheticCamera camera(*rig, camera_options);
    const Eigen::Vector3d offset =
        r->personal.camera_from_model.cast<double>() *
            MouthCentre(r->personal.model).cast<double>() -
        camera.CameraFromModel().cast<double>() * MouthCentre(*rig).cast<double>();
    hinge[larger] = JawHingeDistance(*rig);
    std::printf(
        "%s: jaw hinge %.1f mm from the mouth centre, b0's %.1f mm; b0's mouth centre - the rig's "
        "%.1f %.1f %.1f mm; identity",
        head, 1000 * hinge[larger], 1000 * JawHingeDistance(r->personal.model), 1000 * offset.x(),
        1000 * offset.y(), 1000 * offset.z());
    for (double a : r->personal.identity) std::printf(" %.2f", a);
    std::printf("\n");
  }
  // The measure on the heads' known relation: mit is plain 1.27x larger.
  EXPECT_NEAR(hinge[1] / hinge[0], 1.27, 0.02);
}

// The other fits of the same heads, printed for the README ("Why the transfer does not grow with
// mit"): with a fitted scale, with the identity held within 4 sd, and through the headset.
TEST(RigComparison, RealFacecapHeadsOtherFits) {
  if (AssetsRef().empty()) GTEST_SKIP() << "FACECAST_ASSETS_REF not set";
  for (const char* head : {"facecap_plain.glb", "facecap_head_generic_mit.glb"}) {
    if (!HaveAssets(head, "facial.csv")) GTEST_SKIP() << head << " not available";
    Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / head);
    ASSERT_TRUE(rig.ok()) << rig.message();
    RigComparisonOptions scaled;
    scaled.personalize.fit_scale = true;
    Result<RigComparison> with_scale = CompareWithRig(Generic(), *rig, scaled);
    ASSERT_TRUE(with_scale.ok()) << with_scale.message();
    const auto [lo, hi, ratio, cosine] = Spread(*with_scale);
    std::printf(
        "%s with --fit-scale: scale %.4f, b0's jaw hinge %.1f mm; ours/rig %.2f-%.2f, error/rig "
        "%.2f, cosine %.2f\n",
        head, with_scale->fitted_scale, 1000 * JawHingeDistance(with_scale->personal.model), lo, hi,
        ratio, cosine);
    // With the identity held within 4 sd (PersonalizeOptions::identity_limit_sd): printed, and
    // the box holds.
    RigComparisonOptions boxed;
    boxed.personalize.identity_limit_sd = 4.0;
    for (bool through_headset : {false, true}) {
      boxed.headset = through_headset;
      Result<RigComparison> b = CompareWithRig(Generic(), *rig, boxed);
      ASSERT_TRUE(b.ok()) << b.message();
      const auto [b_lo, b_hi, b_ratio, b_cosine] = Spread(*b);
      std::printf(
          "%s, identity within 4 sd%s: b0's jaw hinge %.1f mm; ours/rig %.2f-%.2f, error/rig "
          "%.3f, cosine %.3f\n",
          head, through_headset ? ", through the headset" : "",
          1000 * JawHingeDistance(b->personal.model), b_lo, b_hi, b_ratio, b_cosine);
      for (double a : b->personal.identity) EXPECT_LE(std::abs(a), 4.0 + 1e-9);
    }
    // Through the headset, as tracking personalises (the upper face hidden): printed.
    RigComparisonOptions headset;
    headset.headset = true;
    Result<RigComparison> hidden = CompareWithRig(Generic(), *rig, headset);
    ASSERT_TRUE(hidden.ok()) << hidden.message();
    std::printf("%s through the headset:\n%s", head, FormatRigComparison(*hidden).c_str());
    std::printf("%s through the headset: b0's jaw hinge %.1f mm; identity", head,
                1000 * JawHingeDistance(hidden->personal.model));
    for (double a : hidden->personal.identity) std::printf(" %.2f", a);
    std::printf("\n");
  }
}

}  // namespace
}  // namespace facecast::capture::face
