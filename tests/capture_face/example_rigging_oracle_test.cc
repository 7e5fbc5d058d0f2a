// Where the personal model's correlation on the real heads is lost (issue 9 point 5): the
// facecap heads personalised and example-rigged as example_rigging_test does, each oracle (what a
// user lacks: the rig's own targets, every example's performed weights, the renderer's poses)
// swapped in alone, and the Live Link `facial.csv` (another wearing) tracked on depth alone.
//  (a) the examples' weights held at the performed truth during the rigging;
//  (b) the rig's own targets carried onto the personal b0 (CarryRigTargets, rig_comparison.h), no
//      rigging; and onto the rigged b0;
//  (c) a noise-free enrolment; 15 frames per example instead of 3;
//  (d) the pose lock's error against the renderer's pose (the take's and the examples'), for the
//      personal model and for the true rig; the examples' poses held at the renderer's;
//  (e) per channel, which channels the estimates' errors move with (their cross-correlation).
// (d) was the cause: the examples' poses, locked and refined on the expressions, were 0.9-1.3 mm
// off; the last variant is the fix (each example's pose locked on its rest, rest_depth, and each
// rest a neutral example too).
// About 20 s of CPU per variant and enrolment (minutes under load; FACECAST_ORACLE_VARIANTS=1,10
// runs only those): labelled slow. The table is capture/face/README.md's "Where the correlation
// goes".
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "example_rigging_measure.h"

namespace facecast::capture::face::rigging_test {
namespace {

// RMS over `model`'s vertices that `truth` shows in the image (facing the camera, not the mouth's
// inside nor the eyes) of how far `estimate` puts them from where `truth` does, metres.
double PoseErrorM(const FaceModel& model, const Eigen::Isometry3f& estimate,
                  const Eigen::Isometry3f& truth, const CameraIntrinsics& k) {
  double sum = 0.0;
  int n = 0;
  for (int v = 0; v < model.neutral.vertex_count(); ++v) {
    if (model.parts[v] == VertexPart::kMouthInterior || model.parts[v] == VertexPart::kEye)
      continue;
    const Eigen::Vector3f p = truth * model.neutral.positions[v];
    const Eigen::Vector3f nn = truth.linear() * model.neutral.normals[v];
    if (p.z() <= 0.0f || -nn.dot(p.normalized()) < 0.2f) continue;
    const float x = k.fx * p.x() / p.z() + k.cx, y = k.fy * p.y() / p.z() + k.cy;
    if (x < 0 || y < 0 || x > k.width - 1 || y > k.height - 1) continue;
    sum += (estimate * model.neutral.positions[v] - p).squaredNorm();
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) : 0.0;
}

// Pearson correlation of two series (0 when either is flat).
double Correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const double n = static_cast<double>(a.size());
  double ma = 0.0, mb = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) ma += a[i] / n, mb += b[i] / n;
  double va = 0.0, vb = 0.0, cov = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    va += (a[i] - ma) * (a[i] - ma);
    vb += (b[i] - mb) * (b[i] - mb);
    cov += (a[i] - ma) * (b[i] - mb);
  }
  return va > 0.0 && vb > 0.0 ? cov / std::sqrt(va * vb) : 0.0;
}

struct Variant {
  const char* name = "";
  bool rig = true;              // Example rigging on (else the personal model as personalised).
  bool hold_performed = false;  // (a)
  bool carry_targets = false;   // (b): the rig's own targets on the model's b0.
  int frames = 3;               // (c)
  bool noise_free = false;      // (c)
  bool held_poses = false;      // (d) The examples' poses held at the renderer's.
  int free_rings = -1;          // ExampleRiggingOptions' (-1: its default).
  int iterations = -1;
  bool rest = false;  // The examples' rests (RiggingExample::rest_depth): the fix.
};

struct Outcome {
  LowerFaceScore score;
  std::array<double, kChannelCount> correlation{};  // NAN: the channel does not move.
  double take_pose_m = 0.0;                         // (d) The take's lock, personal model.
  double examples_pose_m = 0.0;                     // (d) The examples' poses, RMS over them.
  double weights_rmse = 0.0;                        // The examples' weights vs performed.
  std::vector<std::vector<Weights>> take;           // Estimates (for (e)).
};

// One head personalised once (its wearing `seed`), the take sampled.
struct Head {
  FaceModel rig;
  PersonalizeResult personal;
  Eigen::Isometry3f rig_pose;  // The personalisation's wearing, camera_from_rig.
  std::vector<Weights> performance;
  bool ok = false;
};

Head LoadHead(const char* file, std::uint64_t seed) {
  Head h;
  Result<FaceModel> rig = LoadFaceModelAny(AssetsRef() / "gltf/facecap" / file);
  EXPECT_TRUE(rig.ok()) << rig.message();
  h.performance = LiveLinkTake("facial.csv", 30.0, 300);
  if (!rig.ok() || h.performance.empty()) return h;
  h.rig = std::move(*rig);
  cv::Mat unused;
  Result<PersonalizeResult> personal = PersonalizeThroughHeadset(h.rig, seed, &unused, &h.rig_pose);
  EXPECT_TRUE(personal.ok()) << personal.message();
  if (!personal.ok()) return h;
  h.personal = std::move(*personal);
  h.ok = true;
  return h;
}

Outcome Run(const Head& head, std::uint64_t seed, std::uint64_t enrol_seed, const Variant& v) {
  Outcome out;
  cv::Mat neutral_depth;
  {
    SyntheticCamera camera(head.rig, Headset(seed));
    std::vector<RgbdFrame> frames(10);
    for (std::size_t f = 0; f < frames.size(); ++f)
      camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
    neutral_depth = MedianDepthImage(frames);
  }
  PersonalFace face = head.personal.face;
  const Eigen::Isometry3f rig_to_personal = head.rig_pose.inverse() * face.camera_from_model;
  CameraIntrinsics k;
  if (v.rig) {
    std::vector<Weights> performed;
    std::vector<RiggingExample> examples =
        Enrol(head.rig, enrol_seed, &performed, &k, v.frames, v.noise_free, v.rest);
    examples.push_back(NeutralExample(neutral_depth));
    performed.push_back(Weights{});
    ExampleRiggingOptions o;
    if (v.free_rings >= 0) o.free_rings = v.free_rings;
    if (v.iterations >= 0) o.iterations = v.iterations;
    std::vector<Eigen::Isometry3f> true_poses;
    for (std::size_t e = 0; e + 1 < examples.size(); ++e) {
      true_poses.push_back(
          SyntheticCamera(head.rig, Headset(enrol_seed + 1000 + e)).CameraFromModel() *
          rig_to_personal);
    }
    true_poses.push_back(face.camera_from_model);  // The personalisation's own neutral.
    if (v.held_poses) o.held_poses = true_poses;
    if (v.hold_performed) {
      for (std::size_t e = 0; e < examples.size(); ++e) examples[e].prompt = performed[e];
      o.prompted_alternations = o.iterations + 1;
    }
    Result<ExampleRiggingResult> r =
        RigFromExamples(k, examples, face.camera_from_model, o, &face.model);
    EXPECT_TRUE(r.ok()) << r.message();
    if (!r.ok()) return out;
    double pose2 = 0.0, w2 = 0.0;
    for (std::size_t e = 0; e + 1 < examples.size(); ++e) {
      pose2 += std::pow(PoseErrorM(face.model, r->poses[e], true_poses[e], k), 2);
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
        w2 += std::pow(r->weights[e][c] - performed[e][c], 2);
    }
    out.examples_pose_m = std::sqrt(pose2 / (examples.size() - 1));
    out.weights_rmse = std::sqrt(w2 / ((examples.size() - 1) * kLowerChannelCount));
  }
  if (v.carry_targets) {
    SyntheticCamera camera(head.rig, Headset(seed));
    Result<FaceModel> carried =
        CarryRigTargets(face.model, face.camera_from_model.cast<double>(), head.rig,
                        head.rig_pose.cast<double>(), camera.intrinsics(), RigComparisonOptions{});
    EXPECT_TRUE(carried.ok()) << carried.message();
    if (!carried.ok()) return out;
    face.model = std::move(*carried);
  }
  // The take, another wearing (seed + 1), the pose locked on its first frame.
  SyntheticCamera camera(head.rig, Headset(seed + 1));
  k = camera.intrinsics();
  auto tracker = FaceTracker::Create(face.model, k, face.camera_from_model, TrackerOptions{});
  EXPECT_TRUE(tracker.ok()) << tracker.message();
  if (!tracker.ok()) return out;
  std::vector<Weights> estimates;
  RgbdFrame frame;
  TrackResult tr;
  for (std::size_t f = 0; f < head.performance.size(); ++f) {
    camera.Render(head.performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    if (f == 0) {
      (*tracker)->LockPose(frame);
      out.take_pose_m = PoseErrorM(face.model, (*tracker)->camera_from_model(),
                                   camera.CameraFromModel() * rig_to_personal, k);
    }
    (*tracker)->Track(frame, nullptr, &tr);
    estimates.push_back(tr.weights);
  }
  out.score = ScoreLowerFace(head.performance, estimates, 0.01);
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    std::vector<double> a, b;
    for (std::size_t f = 0; f < estimates.size(); ++f)
      a.push_back(head.performance[f][c]), b.push_back(estimates[f][c]);
    double m = 0.0, s = 0.0;
    for (double x : a) m += x / a.size();
    for (double x : a) s += (x - m) * (x - m) / a.size();
    out.correlation[c] = std::sqrt(s) > 0.01 ? Correlation(a, b) : NAN;
  }
  out.take.push_back(std::move(estimates));
  return out;
}

// (e) The pairs of channels whose estimate errors move together most (|correlation|, over the
// channels whose error moves: sd > 0.01), the strongest first.
void PrintConfusions(const char* label, const std::vector<Weights>& truth,
                     const std::vector<Weights>& estimates) {
  std::array<std::vector<double>, kChannelCount> err;
  std::array<bool, kChannelCount> moves{};
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double m = 0.0, s = 0.0;
    for (std::size_t f = 0; f < truth.size(); ++f) err[c].push_back(estimates[f][c] - truth[f][c]);
    for (double x : err[c]) m += x / err[c].size();
    for (double x : err[c]) s += (x - m) * (x - m) / err[c].size();
    moves[c] = std::sqrt(s) > 0.01;
  }
  std::vector<std::pair<double, std::pair<int, int>>> pairs;
  for (int a = kFirstLowerChannel; a < kChannelCount; ++a)
    for (int b = a + 1; b < kChannelCount; ++b)
      if (moves[a] && moves[b]) pairs.push_back({Correlation(err[a], err[b]), {a, b}});
  std::sort(pairs.begin(), pairs.end(),
            [](const auto& x, const auto& y) { return std::abs(x.first) > std::abs(y.first); });
  std::printf("%s: error cross-correlation, strongest pairs:", label);
  for (std::size_t i = 0; i < pairs.size() && i < 8; ++i) {
    std::printf(" %s/%s %+.2f", std::string(kChannels[pairs[i].second.first].name).c_str(),
                std::string(kChannels[pairs[i].second.second].name).c_str(), pairs[i].first);
  }
  std::printf("\n");
}

void Oracles(const char* file, std::uint64_t seed) {
  if (!HaveAssets(file, "facial.csv"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF or " << file << " absent";
  const Head head = LoadHead(file, seed);
  ASSERT_TRUE(head.ok);
  // Every variant but the last is the enrolment without rests (each example's pose locked and
  // refined on the expression itself), as before the fix; the last is the fix.
  const std::vector<Variant> variants = {
      {.name = "personal (no rigging)", .rig = false},
      {.name = "rigged, poses from the expressions (before)"},
      {.name = "(a) rigged, weights held at performed", .hold_performed = true},
      {.name = "(b) personal b0 + rig's targets", .rig = false, .carry_targets = true},
      {.name = "(b) rigged b0 + rig's targets", .carry_targets = true},
      {.name = "(c) rigged, noise-free enrolment", .noise_free = true},
      {.name = "(c) rigged, 15 frames per example", .frames = 15},
      {.name = "(d) rigged, examples' poses held at the renderer's", .held_poses = true},
      {.name = "rigged, corrections on 6 rings", .free_rings = 6},
      {.name = "rigged, 10 alternations", .iterations = 10},
      {.name = "rigged, poses locked on each example's rest (now)", .rest = true},
  };

  // FACECAST_ORACLE_VARIANTS=1,7 (indices into the list): only those (for development).
  std::vector<char> wanted(variants.size(), 1);
  if (const char* only = std::getenv("FACECAST_ORACLE_VARIANTS")) {
    wanted.assign(variants.size(), 0);
    for (const char* p = only; *p != 0;) {
      char* end = nullptr;
      const long i = std::strtol(p, &end, 10);
      if (end == p) break;
      if (i >= 0 && i < static_cast<long>(variants.size())) wanted[i] = 1;
      p = *end == ',' ? end + 1 : end;
    }
  }
  // The true rig's own pose lock on the take (d).
  {
    SyntheticCamera camera(head.rig, Headset(seed + 1));
    auto t = FaceTracker::Create(head.rig, camera.intrinsics(), NominalCameraFromModel(head.rig),
                                 TrackerOptions{});
    ASSERT_TRUE(t.ok());
    RgbdFrame frame;
    camera.Render(head.performance[0], Eigen::Isometry3f::Identity(), 0.0, &frame);
    (*t)->LockPose(frame);
    std::printf("%s: (d) the true rig's lock on the take: %.3f mm from the renderer's pose\n", file,
                1000 * PoseErrorM(head.rig, (*t)->camera_from_model(), camera.CameraFromModel(),
                                  camera.intrinsics()));
  }
  std::vector<double> mean_corr(variants.size(), 0.0);
  const std::uint64_t enrolments[] = {seed + 500, seed + 700};
  for (std::uint64_t enrol : enrolments) {
    for (std::size_t i = 0; i < variants.size(); ++i) {
      const Variant& v = variants[i];
      if (!wanted[i]) continue;
      if (!v.rig && enrol != enrolments[0]) continue;  // No enrolment: the same every time.
      const Outcome o = Run(head, seed, enrol, v);
      mean_corr[i] += o.score.correlation / (v.rig ? 2.0 : 1.0);
      std::printf(
          "%s enrol %llu | %s | RMSE %.4f | corr %.3f (%d) | take pose %.2f mm | examples' pose "
          "%.2f mm | examples' weights RMSE %.3f | per channel:",
          file, static_cast<unsigned long long>(enrol), v.name, o.score.rmse, o.score.correlation,
          o.score.moving, 1000 * o.take_pose_m, 1000 * o.examples_pose_m, o.weights_rmse);
      for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
        if (!std::isnan(o.correlation[c]))
          std::printf(" %s %.2f", std::string(kChannels[c].name).c_str(), o.correlation[c]);
      std::printf("\n");
      if (!o.take.empty() && (i == 1 || i == 3))
        PrintConfusions(v.name, head.performance, o.take[0]);
      std::fflush(stdout);
    }
  }
  std::printf("%s mean correlation per variant:", file);
  for (std::size_t i = 0; i < variants.size(); ++i)
    std::printf(" | %s %.3f", variants[i].name, mean_corr[i]);
  std::printf("\n");
  // The oracle of B's shape (the rig's own targets on the personal b0) must beat the personal
  // model without rigging: it is the best B can be on that b0.
  if (wanted[0] && wanted[3]) {
    EXPECT_GT(mean_corr[3], mean_corr[0]);
  }
  // The fix against what it fixes, and the goal it reaches (measured over the two enrolments: plain
  // 0.663 -> 0.873, mit 0.728 -> 0.869; goal 0.85).
  if (wanted[1] && wanted[10]) {
    EXPECT_GT(mean_corr[10], mean_corr[1] + 0.08);
    EXPECT_GE(mean_corr[10], 0.85);
  }
}

TEST(ExampleRiggingOracles, FacecapPlain) { Oracles("facecap_plain.glb", 5); }
TEST(ExampleRiggingOracles, FacecapGenericMit) { Oracles("facecap_head_generic_mit.glb", 15); }

}  // namespace
}  // namespace facecast::capture::face::rigging_test
