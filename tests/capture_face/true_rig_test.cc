// The true-rig test and what it rests on: the head frame found from a rig's own
// geometry, the headset body's occlusion and its per-wearing seat in the synthetic camera, glTF
// heads read through node transforms, skins and textures, and the robust headset-pose lock. With
// the rig that made the images as the face model, what is left of the error is the pose and the
// solver's, not the model's.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "counting_allocator.h"
#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/landmark_transfer.h"
#include "facecast/capture/face/lip_landmarks.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/frame.h"
#include "linearisation_measure.h"

namespace facecast::capture::face {
namespace {

namespace fs = std::filesystem;

float AngleDeg(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b) {
  return Eigen::AngleAxisf(a * b.transpose()).angle() * 57.2957795f;
}

TEST(HeadFrame, FollowsTheHeadWhereverTheFilePutsIt) {
  // Independent truth: the generated face is modelled in the glTF frame, so its head frame is the
  // identity rotation at the mouth centre; a copy moved by a known rigid transform (which turns
  // +Z into -Y, as a Z-up modeller would) must give that transform.
  const HeadFrame base = FindHeadFrame(Generic());
  EXPECT_LT(AngleDeg(base.model_from_head.linear(), Eigen::Matrix3f::Identity()), 0.5f);
  EXPECT_LT((base.model_from_head.translation() - MouthCentre(Generic())).norm(), 1e-6f);
  EXPECT_GT(base.nose_tip_head.y(), 0.01f) << "the nose tip is above the mouth";
  EXPECT_GT(base.nose_tip_head.z(), 0.01f) << "and in front of it";
  EXPECT_GT(base.rim_up_m, base.nose_tip_head.y());

  Eigen::Isometry3f move = Eigen::Isometry3f::Identity();
  move.linear() = (Eigen::AngleAxisf(-1.5707963f, Eigen::Vector3f::UnitX()) *
                   Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitZ()))
                      .toRotationMatrix();
  move.translation() = Eigen::Vector3f(0.3f, -0.2f, 1.1f);
  FaceModel moved = Generic();
  for (auto& p : moved.neutral.positions) p = move * p;
  for (auto& n : moved.neutral.normals) n = move.linear() * n;
  for (auto& e : moved.expressions) {
    for (auto& d : e) d = move.linear() * d;
  }
  const HeadFrame h = FindHeadFrame(moved);
  // The yaw (about the file's +Z, here the head's forward) comes from the smile targets; the
  // forward axis snaps to the model axis nearest the lips (-Y here).
  EXPECT_LT(AngleDeg(h.model_from_head.linear(), move.linear()), 0.5f);
  EXPECT_LT((h.model_from_head.translation() - move * base.model_from_head.translation()).norm(),
            1e-5f);
  EXPECT_LT((h.nose_tip_head - base.nose_tip_head).norm(), 1e-4f);
  // The nominal camera moves with the head.
  const Eigen::Isometry3f expected = NominalCameraFromModel(Generic()) * move.inverse();
  const Eigen::Isometry3f got = NominalCameraFromModel(moved);
  EXPECT_LT((got.translation() - expected.translation()).norm(), 1e-4f);
  EXPECT_LT(AngleDeg(got.linear(), expected.linear()), 0.5f);
}

TEST(HeadFrame, TheOriginIsTheMouthsCornersInTheMeshNeverTheLandmarkVertices) {
  // Independent truth: the generator builds the mouth's corners as its landmarks 0 and 1, so on
  // our faces the origin found in the mesh (the lip line's ends) is exactly their midpoint ...
  for (std::uint64_t identity : {0u, 3u, 12u, 31337u}) {
    const FaceModel person = identity == 0 ? Generic() : MakeAvatar(Generic(), identity, true);
    const HeadFrame frame = FindHeadFrame(person);
    EXPECT_EQ(frame.origin, HeadOrigin::kMouthCorners) << "identity " << identity;
    const std::vector<Eigen::Vector3f>& p = person.neutral.positions;
    const Eigen::Vector3f corners = 0.5f * (p[person.landmarks[0]] + p[person.landmarks[1]]);
    EXPECT_LT((frame.model_from_head.translation() - corners).norm(), 1e-6f)
        << "identity " << identity;
    EXPECT_LT((MouthCentre(person) - corners).norm(), 1e-6f);
    // ... and it moves with no landmark vertex: other vertices as the landmarks, or none at all.
    FaceModel moved = person, none = person;
    for (std::int32_t& l : moved.landmarks) l = (l + 37) % person.neutral.vertex_count();
    none.landmarks.clear();
    for (const FaceModel* m : {&moved, &none}) {
      const HeadFrame other = FindHeadFrame(*m);
      EXPECT_TRUE(other.model_from_head.matrix() == frame.model_from_head.matrix())
          << "identity " << identity;
      EXPECT_TRUE(other.nose_tip_head == frame.nose_tip_head);
      EXPECT_EQ(other.rim_up_m, frame.rim_up_m);
    }
  }
  // A deformation that moves the lip line's coincident copies apart (each vertex pushed 0.5 mm
  // along its normal around the corners, where the two lips' normals differ) keeps the corners:
  // the lips' inner edge is found by the mesh's topology around the mouth's interior.
  FaceModel pushed = Generic();
  const std::vector<Eigen::Vector3f>& g = Generic().neutral.positions;
  const int l0 = Generic().landmarks[0], l1 = Generic().landmarks[1];
  std::vector<int> band;  // Within 1 cm (in x) of either corner.
  for (int v = 0; v < pushed.neutral.vertex_count(); ++v) {
    if (std::min(std::abs(g[v].x() - g[l0].x()), std::abs(g[v].x() - g[l1].x())) > 0.01f) continue;
    band.push_back(v);
    pushed.neutral.positions[v] += 0.0005f * pushed.neutral.normals[v];
  }
  auto coincident = [&](const std::vector<Eigen::Vector3f>& x) {
    int pairs = 0;
    for (std::size_t i = 0; i < band.size(); ++i)
      for (std::size_t j = i + 1; j < band.size(); ++j)
        pairs += (x[band[i]] - x[band[j]]).norm() < 1e-5f;
    return pairs;
  };
  const std::vector<Eigen::Vector3f>& q = pushed.neutral.positions;
  const int before = coincident(g), after = coincident(q);
  EXPECT_GT(before, 4) << "the lip line's copies coincide near the corners";
  EXPECT_LT(after, before / 2) << "and the push moves them apart";
  EXPECT_LT((FindHeadFrame(pushed).model_from_head.translation() - 0.5f * (q[l0] + q[l1])).norm(),
            1e-6f);
  // Without a lip line (the mouth's triangles and its twins gone) the lips' motion centroid;
  // without lip targets either, the mesh's centroid.
  FaceModel closed = Generic();
  closed.neutral.indices.clear();
  EXPECT_EQ(FindHeadFrame(closed).origin, HeadOrigin::kLipMotion);
  for (const char* name : {"mouthFunnel", "mouthPucker", "mouthRollLower", "mouthRollUpper"})
    closed.has_expression[*ChannelIndex(name)] = false;
  const HeadFrame centroid = FindHeadFrame(closed);
  EXPECT_EQ(centroid.origin, HeadOrigin::kMeshCentroid);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& c : closed.neutral.positions) mean += c.cast<double>();
  mean /= static_cast<double>(closed.neutral.positions.size());
  EXPECT_LT((centroid.model_from_head.translation().cast<double>() - mean).norm(), 1e-6);
}

// The same definition on the real rigs, which model their lips apart (a boundary loop, not our
// slit): the origin is the opening's ends' midpoint, the lip landmarks' corners (lip_landmarks.h)
// share it, and it lies on the face's plane of symmetry, which nothing in the definition looks for:
// the neutral mirrored about the head frame's x = 0 lands on itself around the mouth.
TEST(HeadFrame, OnTheFacecapHeadsTheOriginIsTheMouthOpeningsCornersOnTheMidline) {
  for (const char* file : {"facecap_plain.glb", "facecap_head_generic_mit.glb"}) {
    const fs::path path = AssetsRef() / "gltf/facecap" / file;
    if (AssetsRef().empty() || !fs::exists(path)) GTEST_SKIP() << path << " absent";
    Result<FaceModel> head = LoadFaceModelAny(path);
    ASSERT_TRUE(head.ok()) << head.message();
    const HeadFrame frame = FindHeadFrame(*head);
    EXPECT_EQ(frame.origin, HeadOrigin::kMouthCorners) << file;
    Result<LipLandmarks> marks = FindLipLandmarks(*head);
    ASSERT_TRUE(marks.ok()) << marks.message();
    const std::vector<Eigen::Vector3f>& p = head->neutral.positions;
    const Eigen::Vector3f corners = 0.5f * (p[marks->vertices[0]] + p[marks->vertices[1]]);
    EXPECT_LT((frame.model_from_head.translation() - corners).norm(), 1e-6f) << file;
    // Mirrored about x = 0, the vertices within 3 cm of the origin land on the mesh's vertices
    // (the heads are not exactly symmetric: measured 0.07 / 0.09 mm on average).
    const Eigen::Isometry3f head_from_model = frame.model_from_head.inverse();
    std::vector<Eigen::Vector3f> h;
    for (const Eigen::Vector3f& q : p) h.push_back(head_from_model * q);
    double mean_mm = 0.0;
    int n = 0;
    for (const Eigen::Vector3f& q : h) {
      if (q.norm() > 0.03f) continue;
      const Eigen::Vector3f mirrored(-q.x(), q.y(), q.z());
      float best = 1e9f;
      for (const Eigen::Vector3f& r : h) best = std::min(best, (r - mirrored).squaredNorm());
      mean_mm += 1000.0 * std::sqrt(best);
      ++n;
    }
    mean_mm /= std::max(n, 1);
    // How far the origin moved from the lips' motion centroid, the origin of a rig without
    // landmarks before (what render --avatar aimed at).
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double weight = 0.0;
    for (const char* name : {"mouthFunnel", "mouthPucker", "mouthRollLower", "mouthRollUpper"}) {
      const int c = *ChannelIndex(name);
      for (std::size_t v = 0; head->has_expression[c] && v < p.size(); ++v) {
        const double w = head->expressions[c][v].squaredNorm();
        sum += w * p[v].cast<double>(), weight += w;
      }
    }
    const Eigen::Vector3f shift = head_from_model.linear() * (frame.model_from_head.translation() -
                                                              (sum / weight).cast<float>());
    std::printf(
        "%s: origin at the mouth opening's corners, %d vertices within 3 cm mirror onto the mesh "
        "to "
        "%.3f mm on average; from the lips' motion centroid (head frame) %+.2f / %+.2f / %+.2f "
        "mm\n",
        file, n, mean_mm, 1000 * shift.x(), 1000 * shift.y(), 1000 * shift.z());
    EXPECT_GT(n, 100);
    EXPECT_LT(mean_mm, 0.5) << file;
  }
}

// Depth-only tracking must not depend on which vertices the lip regressor uses: it once did, when
// the origin was the landmark corners' midpoint and the pose lock's coarse search turned about it
// (facecap mit, wearing 15: correlation 0.806 with the landmarks as personalised, 0.750 with
// AdaptLandmarks'). Our person 31337, personalised, through the headset: with its landmarks moved
// to vertices 2-4 mm away (the corners and the others that have one facing forward), the same
// estimates, frame by frame.
TEST(PoseLock, DepthOnlyTrackingDoesNotDependOnTheLandmarkVertices) {
  const FaceModel person = OurPerson31337();
  SyntheticCamera camera(person, SyntheticCameraOptions{});
  Result<PersonalizeResult> personal = PersonaliseFromNeutral(camera);
  ASSERT_TRUE(personal.ok()) << personal.message();
  const FaceModel& model = personal->face.model;
  FaceModel repicked = model;
  const std::vector<Eigen::Vector3f>& p = model.neutral.positions;
  // The personal model keeps the generator's corner vertices (and so its nominal headset pose).
  EXPECT_LT((MouthCentre(model) - 0.5f * (p[model.landmarks[0]] + p[model.landmarks[1]])).norm(),
            1e-6f);
  int repicked_count = 0;
  for (std::int32_t& l : repicked.landmarks) {
    int best = l;
    float best_d = 1e9f;
    for (int v = 0; v < model.neutral.vertex_count(); ++v) {
      const float d = (p[v] - p[l]).norm();
      if (model.parts[v] != model.parts[l] || model.neutral.normals[v].z() < 0.3f || d < 0.002f ||
          d > 0.004f)
        continue;
      if (std::abs(d - 0.003f) < best_d) best_d = std::abs(d - 0.003f), best = v;
    }
    repicked_count += best != l;
    l = best;
  }
  EXPECT_NE(repicked.landmarks[0], model.landmarks[0]);
  EXPECT_NE(repicked.landmarks[1], model.landmarks[1]);
  EXPECT_GE(repicked_count, 12);
  const float corners_moved_mm =
      1000.0f * (0.5f * (p[repicked.landmarks[0]] + p[repicked.landmarks[1]]) -
                 0.5f * (p[model.landmarks[0]] + p[model.landmarks[1]]))
                    .norm();
  EXPECT_GT(corners_moved_mm, 1.0f) << "the landmark corners' midpoint moves";
  const auto performance = RandomPerformance(7, 45, 30.0);
  const auto as_personalised =
      TrackThroughHeadset(person, model, personal->face.camera_from_model, performance, 41);
  const auto moved =
      TrackThroughHeadset(person, repicked, personal->face.camera_from_model, performance, 41);
  ASSERT_EQ(moved.size(), as_personalised.size());
  int differ = 0;
  for (std::size_t f = 0; f < moved.size(); ++f) differ += moved[f] != as_personalised[f];
  const LowerFaceScore score = ScoreLowerFace(performance, as_personalised, 0.01),
                       score_moved = ScoreLowerFace(performance, moved, 0.01);
  std::printf(
      "our person 31337 through the headset, depth only: %d of %zu landmarks re-picked, their "
      "corners' midpoint moved %.2f mm; %d of %zu frames differ; RMSE / correlation %.4f / %.3f "
      "as personalised, %.4f / %.3f re-picked\n",
      repicked_count, repicked.landmarks.size(), corners_moved_mm, differ, moved.size(), score.rmse,
      score.correlation, score_moved.rmse, score_moved.correlation);
  EXPECT_EQ(differ, 0);
}

TEST(SyntheticCamera, TheHeadsetHidesTheFaceAboveItsRimAndNothingBelow) {
  const FaceModel& face = Generic();
  SyntheticCameraOptions open = Clean(), hmd = Clean();
  hmd.hmd = true;
  SyntheticCamera a(face, open), b(face, hmd);
  RgbdFrame fa, fb;
  a.Render({}, Eigen::Isometry3f::Identity(), 0.0, &fa);
  b.Render({}, Eigen::Isometry3f::Identity(), 0.0, &fb);
  const HeadFrame& head = b.head_frame();
  const Eigen::Isometry3f head_from_model = head.model_from_head.inverse();
  const CameraIntrinsics& k = a.intrinsics();
  int above = 0, above_hidden = 0, below = 0, below_same = 0;
  for (const Eigen::Vector3f& p : face.neutral.positions) {
    const Eigen::Vector3f c = a.CameraFromModel() * p;
    const int u = static_cast<int>(std::lround(k.fx * c.x() / c.z() + k.cx));
    const int v = static_cast<int>(std::lround(k.fy * c.y() / c.z() + k.cy));
    if (c.z() <= 0 || u < 0 || v < 0 || u >= k.width || v >= k.height) continue;
    const int da = fa.depth.at<std::uint16_t>(v, u), db = fb.depth.at<std::uint16_t>(v, u);
    if (std::abs(da - c.z() * 1000.0f) > 1.5f) continue;  // Not the visible surface there.
    const float up = (head_from_model * p).y();
    if (up > head.rim_up_m + 0.004f) {
      ++above;
      above_hidden += db == 0 || db < da - 3;  // A hole or the headset in front.
    } else if (up < head.rim_up_m - 0.004f) {
      ++below;
      below_same += db == da;
    }
  }
  ASSERT_GT(above, 50) << "without the headset the camera sees the nose above the rim";
  ASSERT_GT(below, 500);
  EXPECT_EQ(above_hidden, above);
  EXPECT_EQ(below_same, below);
}

TEST(SyntheticCamera, TheSeatIsSeededAndWithinItsBounds) {
  SyntheticCameraOptions o = Clean();
  o.seat_mm = 4.0;
  o.seat_deg = 3.0;
  o.seed = 77;
  SyntheticCamera a(Generic(), o), b(Generic(), o);
  EXPECT_TRUE(a.SeatOffset().isApprox(b.SeatOffset())) << "same seed, same wearing";
  EXPECT_TRUE(a.CameraFromModel().isApprox(b.CameraFromModel()));
  double max_mm = 0.0, max_deg = 0.0, spread = 0.0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    o.seed = seed;
    SyntheticCamera c(Generic(), o);
    const Eigen::Isometry3f& s = c.SeatOffset();
    max_mm = std::max<double>(max_mm, 1000.0 * s.translation().cwiseAbs().maxCoeff());
    max_deg = std::max<double>(max_deg, AngleDeg(s.linear(), Eigen::Matrix3f::Identity()));
    spread += 1000.0 * s.translation().norm() / 40.0;
    // The pose the camera renders from is the nominal one moved by exactly that seat.
    const Eigen::Isometry3f expected =
        NominalCameraFromHead(FindHeadFrame(Generic()), o.distance_m, s);
    EXPECT_TRUE(c.CameraFromModel().isApprox(expected, 1e-5f));
  }
  EXPECT_LE(max_mm, 4.0 + 1e-6);
  EXPECT_LE(max_deg, 3.0 * std::sqrt(3.0) + 1e-3);
  EXPECT_GT(spread, 1.5) << "seats differ between wearings";
  o.seat_mm = o.seat_deg = 0.0;
  SyntheticCamera nominal(Generic(), o);
  EXPECT_TRUE(nominal.SeatOffset().isApprox(Eigen::Isometry3f::Identity()));
  EXPECT_TRUE(nominal.CameraFromModel().isApprox(NominalCameraFromModel(Generic())));
}

TEST(PoseLock, FindsTheSeatFromTheLowerFaceOverManyWearings) {
  // Our own face (identity 7), through the headset, seated up to +-4 mm / 4 degrees per axis: the
  // lock from the nominal pose must land within 0.5 mm / 0.5 degrees every time, and say it is
  // sure.
  const FaceModel person = MakeAvatar(Generic(), 7, true);
  const Eigen::Vector3f mouth = MouthCentre(person);
  double worst_mm = 0.0, worst_deg = 0.0, far_mm = 0.0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    SyntheticCameraOptions o;
    o.hmd = true;
    o.seat_mm = o.seat_deg = 4.0;
    o.seed = 100 + seed;
    SyntheticCamera camera(person, o);
    RgbdFrame frame;
    camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &frame);
    auto tracker = FaceTracker::Create(person, camera.intrinsics(), NominalCameraFromModel(person),
                                       TrackerOptions{});
    ASSERT_TRUE(tracker.ok()) << tracker.message();
    (*tracker)->LockPose(frame);
    const Eigen::Isometry3f& got = (*tracker)->camera_from_model();
    const double mm = 1000.0 * (got * mouth - camera.CameraFromModel() * mouth).norm();
    const double deg = AngleDeg(got.linear(), camera.CameraFromModel().linear());
    const Eigen::Isometry3f nominal = NominalCameraFromModel(person);
    far_mm = std::max<double>(far_mm,
                              1000.0 * (nominal * mouth - camera.CameraFromModel() * mouth).norm());
    worst_mm = std::max(worst_mm, mm);
    worst_deg = std::max(worst_deg, deg);
    EXPECT_FALSE((*tracker)->lock_summary().unsure) << "seed " << seed;
    EXPECT_LT((*tracker)->lock_summary().inlier_rmse, 0.0012) << "seed " << seed;
  }
  std::printf(
      "pose lock over 6 wearings (+-4 mm/deg, up to %.1f mm off nominal at the mouth): "
      "worst error %.2f mm, %.2f deg\n",
      far_mm, worst_mm, worst_deg);
  EXPECT_GT(far_mm, 3.0) << "the seats are far enough off nominal to matter";
  EXPECT_LT(worst_mm, 0.5);
  EXPECT_LT(worst_deg, 0.5);
}

// TrackerOptions::rim_margin_m (0.5 mm by default; negative = off): with it, depth at or above the
// headset's rim is no partner, so a frame whose only depth is the headset's inside associates
// nothing and keeps the weights; without it the samples above the rim land on the headset's
// underside.
TEST(PoseLock, TheRimOptionTakesTheHeadsetsInsideForNoFace) {
  const FaceModel person = MakeAvatar(Generic(), 7, true);
  SyntheticCameraOptions o;
  o.hmd = true;
  SyntheticCamera camera(person, o);
  RgbdFrame frame;
  camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &frame);
  const CameraIntrinsics& k = camera.intrinsics();
  const double rim_y = -FindHeadFrame(person).rim_up_m;
  RgbdFrame inside = frame;
  inside.depth = frame.depth.clone();
  int headset = 0;
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < k.width; ++x) {
      std::uint16_t& d = inside.depth.at<std::uint16_t>(y, x);
      const double z = d * k.depth_unit_m;
      if (d != 0 && (y - k.cy) / k.fy * z < rim_y + 0.0005) {
        ++headset;
      } else {
        d = 0;
      }
    }
  }
  ASSERT_GT(headset, 2000) << "the headset's underside is in view";
  TrackerOptions exact;
  exact.lock_icp_iterations = 0;  // The camera's pose, no lock: only the rejection is tested.
  exact.pose_memory_frames = 0;
  TrackerOptions rim = exact;
  exact.rim_margin_m = -1.0;
  EXPECT_EQ(rim.rim_margin_m, 0.0005) << "on by default";
  int associated[2] = {0, 0};
  for (int use_rim = 0; use_rim < 2; ++use_rim) {
    auto tracker = FaceTracker::Create(person, k, camera.CameraFromModel(), use_rim ? rim : exact);
    ASSERT_TRUE(tracker.ok()) << tracker.message();
    (*tracker)->LockPose(frame);
    TrackResult face, only_headset;
    (*tracker)->Track(frame, nullptr, &face);
    EXPECT_GT(face.associated, 400) << "the face below the rim is tracked, rim " << use_rim;
    EXPECT_LT(face.rms_residual_m, 0.0012);
    (*tracker)->Track(inside, nullptr, &only_headset);
    associated[use_rim] = only_headset.associated;
    if (use_rim) {
      EXPECT_EQ(only_headset.confidence, 0.0);
      EXPECT_TRUE(only_headset.flags & kLowerFaceLost);
    }
  }
  std::printf(
      "a frame of the headset's inside alone: %d samples associated without the rim, %d with\n",
      associated[0], associated[1]);
  EXPECT_GT(associated[0], 0);
  EXPECT_EQ(associated[1], 0);
}

TEST(PoseLock, SaysWhenItIsUnsureAndFlagsTheFrames) {
  // The camera sees something that is not this face (a tilted plane at the face's distance): the
  // lock cannot be sure, and every frame carries kLowerFaceLost.
  const FaceModel& face = Generic();
  SyntheticCamera camera(face, Clean());
  const CameraIntrinsics& k = camera.intrinsics();
  RgbdFrame frame;
  camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &frame);
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < k.width; ++x)
      frame.depth.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(150 + (x - 160) / 8);
  }
  auto tracker = FaceTracker::Create(face, k, NominalCameraFromModel(face), TrackerOptions{});
  ASSERT_TRUE(tracker.ok()) << tracker.message();
  (*tracker)->LockPose(frame);
  EXPECT_TRUE((*tracker)->lock_summary().unsure)
      << "confidence " << (*tracker)->lock_summary().confidence;
  TrackResult r;
  (*tracker)->Track(frame, nullptr, &r);
  EXPECT_NE(r.flags & kLowerFaceLost, 0u);
  // The real face, by contrast, locks surely and its frames are not flagged.
  RgbdFrame good;
  camera.Render({}, Eigen::Isometry3f::Identity(), 0.0, &good);
  auto sure = FaceTracker::Create(face, k, NominalCameraFromModel(face), TrackerOptions{});
  (*sure)->LockPose(good);
  EXPECT_FALSE((*sure)->lock_summary().unsure);
  (*sure)->Track(good, nullptr, &r);
  EXPECT_EQ(r.flags & kLowerFaceLost, 0u);
}

TEST(LandmarkTransfer, FindsTheGeneratedLandmarksOnAnotherPersonsFace) {
  // Independent truth: a generated person has the generator's landmarks; stripped of them, the
  // transfer from the mean face must find points near them on their geometry (measured: mean 2.5
  // and 4.3 mm, worst 6.2 / 7.4 mm: identity 12's upper lip outline lands 6-7 mm low; the lips are
  // about 10 mm tall). With the generator's lip channels confined to the lip red it was 2.0 / 3.5,
  // worst 4.8, when both frames started from the lips' motion centroid (now the mouth's corners):
  // ARKit's lip channels (rolls, press, funnel) move the skin 2-4 cm around the lips too.
  for (std::uint64_t identity : {3u, 12u}) {
    FaceModel person = MakeAvatar(Generic(), identity, true);
    const std::vector<std::int32_t> truth = person.landmarks;
    person.landmarks.clear();
    Result<std::vector<std::int32_t>> found = TransferLipLandmarks(Generic(), person);
    ASSERT_TRUE(found.ok()) << found.message();
    ASSERT_EQ(found->size(), truth.size());
    double mean_mm = 0.0, worst_mm = 0.0;
    for (std::size_t l = 0; l < truth.size(); ++l) {
      const double mm =
          1000.0 *
          (person.neutral.positions[(*found)[l]] - person.neutral.positions[truth[l]]).norm();
      mean_mm += mm / truth.size();
      worst_mm = std::max(worst_mm, mm);
    }
    std::printf("landmark transfer onto identity %llu: mean %.2f mm, worst %.2f mm\n",
                static_cast<unsigned long long>(identity), mean_mm, worst_mm);
    EXPECT_LT(mean_mm, 5.0);
    EXPECT_LT(worst_mm, 8.0);
    // The lip-line landmarks keep their lip: the upper copies are not on the lower lip.
    const int jaw = *ChannelIndex("jawOpen");
    for (int l = 12; l < 15; ++l)
      EXPECT_LT(person.expressions[jaw][(*found)[l]].norm(),
                person.expressions[jaw][(*found)[l + 3]].norm())
          << "landmark " << l;
  }
  FaceModel none = Generic();
  none.has_expression[*ChannelIndex("mouthSmileLeft")] = false;
  EXPECT_FALSE(TransferLipLandmarks(Generic(), none).ok());
}

// The delay of the estimates behind the truth, in frames: the peak of the cross-correlation summed
// over the channels that move (truth sd > 0.01), lags -10..10, refined by a parabola through the
// peak and its neighbours.
double DelayFrames(const std::vector<std::array<float, kChannelCount>>& truth,
                   const std::vector<std::array<float, kChannelCount>>& estimates) {
  const int n = static_cast<int>(truth.size());
  std::array<double, 21> sum{};
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double mt = 0.0, me = 0.0;
    for (int f = 0; f < n; ++f) mt += truth[f][c] / n, me += estimates[f][c] / n;
    double vt = 0.0, ve = 0.0;
    for (int f = 0; f < n; ++f)
      vt += std::pow(truth[f][c] - mt, 2), ve += std::pow(estimates[f][c] - me, 2);
    if (std::sqrt(vt / n) <= 0.01 || ve <= 0.0) continue;
    for (int lag = -10; lag <= 10; ++lag) {
      double cov = 0.0;
      for (int f = std::max(0, -lag); f < n - std::max(0, lag); ++f)
        cov += (truth[f][c] - mt) * (estimates[f + lag][c] - me);
      sum[lag + 10] += cov / std::sqrt(vt * ve);
    }
  }
  const int k = static_cast<int>(std::max_element(sum.begin(), sum.end()) - sum.begin());
  double delay = k - 10.0;
  if (k > 0 && k < 20) {
    const double y0 = sum[k - 1], y1 = sum[k], y2 = sum[k + 1];
    if (y0 - 2.0 * y1 + y2 < 0.0) delay += 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2);
  }
  return delay;
}

struct TrueRigFigures {
  double neutral_max = 0.0;              // Largest per-channel mean over the neutral frames.
  double rmse = 0.0;                     // Over the 20 lower channels and the performance frames.
  double correlation = 0.0;              // Mean over the channels that move (truth sd > 0.01).
  double pose_mm = 0.0, pose_deg = 0.0;  // At the end of the performance.
  double lock_confidence = 0.0;
  long allocations = -1;  // In Track() after the lock.
};

// Renders `weights` of `head` as the headset sees it (upper face hidden, seat offset `seed`,
// noise on) and tracks it with the same rig from the nominal pose.
void TrackTrueRig(const FaceModel& head, const std::vector<std::array<float, kChannelCount>>& w,
                  std::uint64_t seed, std::vector<std::array<float, kChannelCount>>* estimates,
                  TrueRigFigures* figures) {
  SyntheticCameraOptions o;
  o.hmd = true;
  o.seat_mm = 3.0;
  o.seat_deg = 3.0;
  o.seed = seed;
  SyntheticCamera camera(head, o);
  auto tracker = FaceTracker::Create(head, camera.intrinsics(), NominalCameraFromModel(head),
                                     TrackerOptions{});
  ASSERT_TRUE(tracker.ok()) << tracker.message();
  RgbdFrame frame;
  TrackResult r;
  estimates->clear();
  for (std::size_t f = 0; f < w.size(); ++f) {
    camera.Render(w[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    if (f == 0) {
      (*tracker)->LockPose(frame);
      figures->lock_confidence = (*tracker)->lock_summary().confidence;
    }
    const long before = facecast::testing::AllocationCount();
    (*tracker)->Track(frame, nullptr, &r);
    if (f == 3) figures->allocations = facecast::testing::AllocationCount() - before;
    EXPECT_EQ(r.flags & kLowerFaceLost, 0u) << "frame " << f;
    estimates->push_back(r.weights);
  }
  const Eigen::Vector3f mouth = MouthCentre(head);
  const Eigen::Isometry3f& got = (*tracker)->camera_from_model();
  figures->pose_mm = 1000.0 * (got * mouth - camera.CameraFromModel() * mouth).norm();
  figures->pose_deg = AngleDeg(got.linear(), camera.CameraFromModel().linear());
}

void CheckTrueRig(const char* file, std::uint64_t seed) {
  if (!HaveAssets(file, "facial.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " or facial.csv absent";
  Result<FaceModel> head = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  ASSERT_TRUE(head.ok()) << head.message();
  Result<ArkitCurves> curves = LoadArkitCurves(AssetsRef() / "curves/livelinkface/facial.csv");
  ASSERT_TRUE(curves.ok()) << curves.message();
  TrueRigFigures fig;
  std::vector<std::array<float, kChannelCount>> estimates;
  // A neutral: 60 frames, every channel 0.
  const std::vector<std::array<float, kChannelCount>> neutral(60,
                                                              std::array<float, kChannelCount>{});
  TrackTrueRig(*head, neutral, seed, &estimates, &fig);
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double mean = 0.0;
    for (const auto& e : estimates) mean += e[c] / estimates.size();
    fig.neutral_max = std::max(fig.neutral_max, mean);
  }
  const double neutral_pose_mm = fig.pose_mm, neutral_pose_deg = fig.pose_deg;
  // A performance: 10 s of the Live Link take (another wearing: another seat).
  std::vector<std::array<float, kChannelCount>> performance(300);
  for (std::size_t f = 0; f < performance.size(); ++f) curves->Sample(f / 30.0, &performance[f]);
  TrackTrueRig(*head, performance, seed + 1, &estimates, &fig);
  const LowerFaceScore score = ScoreLowerFace(performance, estimates, /*moving_sd=*/0.01);
  fig.rmse = score.rmse;
  fig.correlation = score.correlation;
  const int moving = score.moving;
  const double delay = DelayFrames(performance, estimates);
  std::printf(
      "true rig %s (upper face hidden, seat +-3 mm/deg, noise on, depth only): neutral max channel "
      "%.3f (pose error %.2f mm, %.2f deg); performance RMSE %.4f, mean correlation %.3f over %d "
      "moving channels, delay %.2f frames (pose error %.2f mm, %.2f deg); lock confidence %.2f\n",
      file, fig.neutral_max, neutral_pose_mm, neutral_pose_deg, fig.rmse, fig.correlation, moving,
      delay, fig.pose_mm, fig.pose_deg, fig.lock_confidence);
  EXPECT_LT(neutral_pose_mm, 0.6);
  EXPECT_LT(neutral_pose_deg, 0.6);
  EXPECT_LT(fig.pose_mm, 0.6);
  EXPECT_LT(fig.pose_deg, 0.6);
  EXPECT_LE(fig.neutral_max, 0.02);  // The goals (issue 9 point 0).
  EXPECT_LE(fig.rmse, 0.03);
  // Issue 9 point 5's correlation, which the true rig reaches through the temporal model
  // (TrackerOptions' output filter; 0.82 / 0.87 without it), at the price of a short delay.
  EXPECT_GE(fig.correlation, 0.85);
  EXPECT_LT(delay, 1.0) << "frames";
  EXPECT_GE(fig.lock_confidence, 0.5);
  EXPECT_EQ(fig.allocations, 0) << "Track() with the pose refinement allocates nothing";
}

// The same on our own face (no third-party assets needed): avatar 7 through the headset, tracked
// with itself from the nominal pose; a neutral must read neutral and the pose must stay put.
TEST(TrueRig, OurOwnFaceReadsANeutralAsNeutral) {
  const FaceModel person = MakeAvatar(Generic(), 7, true);
  const std::vector<std::array<float, kChannelCount>> neutral(60,
                                                              std::array<float, kChannelCount>{});
  std::vector<std::array<float, kChannelCount>> estimates;
  TrueRigFigures fig;
  TrackTrueRig(person, neutral, 31, &estimates, &fig);
  double worst = 0.0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double mean = 0.0;
    for (const auto& e : estimates) mean += e[c] / estimates.size();
    worst = std::max(worst, mean);
  }
  std::printf(
      "our avatar 7 as its own rig: neutral max channel %.3f, pose error %.2f mm, %.2f deg\n",
      worst, fig.pose_mm, fig.pose_deg);
  EXPECT_LE(worst, 0.02);
  EXPECT_LT(fig.pose_mm, 0.3);
  EXPECT_LT(fig.pose_deg, 0.3);
  EXPECT_EQ(fig.allocations, 0);
}

TEST(TrueRig, FacecapPlainTracksNearExactlyFromTheLowerFace) {
  CheckTrueRig("facecap_plain.glb", 11);
}

TEST(TrueRig, FacecapGenericMitTracksNearExactlyFromTheLowerFace) {
  CheckTrueRig("facecap_head_generic_mit.glb", 21);
}

// Large motions (issue 9): the range-of-motion take's stretch where the jaw opens widest
// (`alex_rom_3.csv` at 10 fps, frames 790-899, scored over 800-899) on the true rig. The depth
// term's normals must follow the expression: with the neutral's normals the residual is measured
// along the wrong direction once the surface turns (measured: plain RMSE 0.27 there against 0.07,
// README "Measured").
void CheckLargeMotion(const char* file, std::uint64_t seed) {
  if (!HaveAssets(file, "alex_rom_3.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " or alex_rom_3.csv absent";
  Result<FaceModel> head = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  ASSERT_TRUE(head.ok()) << head.message();
  Result<ArkitCurves> curves = LoadArkitCurves(AssetsRef() / "curves/livelinkface/alex_rom_3.csv");
  ASSERT_TRUE(curves.ok()) << curves.message();
  constexpr int kFirst = 790, kSettle = 10, kFrames = 110;
  std::vector<std::array<float, kChannelCount>> w(kFrames);
  for (int f = 0; f < kFrames; ++f) curves->Sample((kFirst + f) / 10.0, &w[f]);
  std::vector<linearisation_test::Variant> variants(2);
  variants[0].name = "default (linear normals)";
  variants[1].name = "neutral normals";
  variants[1].options.sample_normals = "neutral";
  const std::vector<linearisation_test::VariantFigures> fig =
      linearisation_test::TrackVariants(*head, w, seed, variants, false);
  ASSERT_EQ(fig.size(), variants.size());
  const std::vector<std::array<float, kChannelCount>> truth(w.begin() + kSettle, w.end());
  LowerFaceScore score[2];
  for (int i = 0; i < 2; ++i) {
    const std::vector<std::array<float, kChannelCount>> e(fig[i].estimates.begin() + kSettle,
                                                          fig[i].estimates.end());
    score[i] = ScoreLowerFace(truth, e, 0.01);
    std::printf(
        "true rig %s, range of motion frames %d-%d [%s]: RMSE %.4f, correlation %.3f over "
        "%d moving channels, pose error %.2f mm, %.2f deg\n",
        file, kFirst + kSettle, kFirst + kFrames - 1, variants[i].name.c_str(), score[i].rmse,
        score[i].correlation, score[i].moving, fig[i].pose_mm, fig[i].pose_deg);
  }
  EXPECT_LT(score[0].rmse, 0.12);
  EXPECT_GT(score[0].correlation, 0.80);
  EXPECT_GT(score[1].rmse, score[0].rmse + 0.05) << "the neutral's normals cost this much here";
  EXPECT_LT(fig[0].pose_mm, 0.6);
  EXPECT_LT(fig[0].pose_deg, 0.6);
}

TEST(TrueRig, FacecapPlainFollowsTheLargestJawMotions) { CheckLargeMotion("facecap_plain.glb", 6); }
TEST(TrueRig, FacecapGenericMitFollowsTheLargestJawMotions) {
  CheckLargeMotion("facecap_head_generic_mit.glb", 16);
}

}  // namespace
}  // namespace facecast::capture::face
