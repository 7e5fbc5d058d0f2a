// Example rigging (example_rigging.h) measured against known truth: our own generated person
// (MakeAvatar, its expressions the generic ones transferred) has an exact b0 and B, and the
// simulated enrolment knows every example's performed weights. Per alternation, the refined model
// is compared with the person's own, vertex by vertex (same topology), and the examples'
// estimated weights with the performed ones.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "example_rigging_measure.h"
#include "face_test_util.h"
#include "facecast/capture/face/example_rigging.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/synthetic_camera.h"

namespace facecast::capture::face::rigging_test {
namespace {

// How far a model (in its own frame, seen from `pose`) is from the person's (seen from
// `true_pose`) over the vertices the camera sees that a lower channel moves.
struct TruthError {
  double b0_m = 0.0, b0_normal_m = 0.0;               // RMS over the vertices.
  std::array<double, kChannelCount> b{}, b_normal{};  // RMS error / RMS truth, per channel.
  double b_mean = 0.0, b_normal_mean = 0.0;
  double weights_rmse = 0.0;  // The examples' weights against the performed ones.
};

std::vector<int> ComparedVertices(const FaceModel& person, const Eigen::Isometry3f& true_pose,
                                  const CameraIntrinsics& k) {
  std::vector<int> out;
  for (int v = 0; v < person.neutral.vertex_count(); ++v) {
    if (person.parts[v] == VertexPart::kMouthInterior || person.parts[v] == VertexPart::kEye)
      continue;
    const Eigen::Vector3f p = true_pose * person.neutral.positions[v];
    const Eigen::Vector3f n = true_pose.linear() * person.neutral.normals[v];
    if (p.z() <= 0.0f || -n.dot(p.normalized()) < 0.2f) continue;
    const float x = k.fx * p.x() / p.z() + k.cx, y = k.fy * p.y() / p.z() + k.cy;
    if (x < 0 || y < 0 || x > k.width - 1 || y > k.height - 1) continue;
    bool moved = false;
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
      moved = moved || person.expressions[c][v].norm() >= 2e-4f;
    if (moved) out.push_back(v);
  }
  return out;
}

TruthError Measure(const FaceModel& person, const Eigen::Isometry3f& true_pose,
                   const FaceModel& model, const Eigen::Isometry3f& pose,
                   const std::vector<int>& vertices) {
  TruthError t;
  const Eigen::Isometry3f to_truth = true_pose.inverse() * pose;
  const double n = static_cast<double>(vertices.size());
  for (int v : vertices) {
    const Eigen::Vector3f d = to_truth * model.neutral.positions[v] - person.neutral.positions[v];
    t.b0_m += d.squaredNorm() / n;
    t.b0_normal_m += std::pow(person.neutral.normals[v].dot(d), 2) / n;
  }
  t.b0_m = std::sqrt(t.b0_m), t.b0_normal_m = std::sqrt(t.b0_normal_m);
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double e = 0, r = 0, en = 0, rn = 0;
    for (int v : vertices) {
      const Eigen::Vector3f truth = person.expressions[c][v];
      const Eigen::Vector3f d = to_truth.linear() * model.expressions[c][v] - truth;
      const Eigen::Vector3f nv = person.neutral.normals[v];
      e += d.squaredNorm(), r += truth.squaredNorm();
      en += std::pow(nv.dot(d), 2), rn += std::pow(nv.dot(truth), 2);
    }
    t.b[c] = r > 0 ? std::sqrt(e / r) : 0.0;
    t.b_normal[c] = rn > 0 ? std::sqrt(en / rn) : 0.0;
    t.b_mean += t.b[c] / kLowerChannelCount;
    t.b_normal_mean += t.b_normal[c] / kLowerChannelCount;
  }
  return t;
}

double WeightsRmse(const std::vector<Weights>& estimated, const std::vector<Weights>& performed) {
  double s = 0.0;
  for (std::size_t e = 0; e < performed.size(); ++e)
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
      s += std::pow(estimated[e][c] - performed[e][c], 2);
  return std::sqrt(s / (performed.size() * kLowerChannelCount));
}

struct RigRun {
  std::vector<TruthError> per_alternation;
  FaceModel model;
};

RigRun Rig(const FaceModel& person, const Eigen::Isometry3f& true_pose, const FaceModel& start,
           const Eigen::Isometry3f& start_pose, const std::vector<RiggingExample>& examples,
           const std::vector<Weights>& performed, const CameraIntrinsics& k,
           ExampleRiggingOptions options, const char* label) {
  RigRun run;
  run.model = start;
  const std::vector<int> vertices = ComparedVertices(person, true_pose, k);
  options.on_alternation = [&](const ExampleRiggingOptions::Alternation& a) {
    TruthError t = Measure(person, true_pose, *a.model, start_pose, vertices);
    t.weights_rmse = WeightsRmse(*a.weights, performed);
    run.per_alternation.push_back(t);
    std::printf(
        "%s alt %d: residual %.3f mm; b0 error %.3f mm (normal %.3f); B error/truth %.3f "
        "(normal %.3f); weights RMSE %.4f\n",
        label, a.alternation, 1000 * a.residual_m, 1000 * t.b0_m, 1000 * t.b0_normal_m, t.b_mean,
        t.b_normal_mean, t.weights_rmse);
  };
  Result<ExampleRiggingResult> r = RigFromExamples(k, examples, start_pose, options, &run.model);
  EXPECT_TRUE(r.ok()) << r.message();
  if (!run.per_alternation.empty()) {
    const TruthError& a = run.per_alternation.front();
    const TruthError& b = run.per_alternation.back();
    std::printf("%s per channel B error/truth (normal) first -> last:", label);
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
      std::printf(" %s %.2f(%.2f)->%.2f(%.2f)", std::string(kChannels[c].name).c_str(), a.b[c],
                  a.b_normal[c], b.b[c], b.b_normal[c]);
    std::printf("\n");
  }
  return run;
}

// The person's own enrolment (seed 5002) plus 10 neutral frames in the wearing 5001 as one more
// example, as the rigging of its exact model (and of a known variation of it) sees them.
struct OwnEnrolment {
  std::vector<RiggingExample> examples;
  std::vector<Weights> performed;
  CameraIntrinsics k;
  Eigen::Isometry3f pose = Eigen::Isometry3f::Identity();  // The neutral's true wearing.
};
OwnEnrolment EnrolOwnPerson(const FaceModel& person) {
  OwnEnrolment out;
  SyntheticCamera camera(person, Headset(5001));
  out.pose = camera.CameraFromModel();
  std::vector<RgbdFrame> frames(10);
  for (std::size_t f = 0; f < frames.size(); ++f)
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
  out.examples = Enrol(person, 5002, &out.performed, &out.k);
  out.examples.push_back(NeutralExample(MedianDepthImage(frames)));
  out.performed.push_back(Weights{});
  return out;
}

// The person's own model (b0 and B exact) refined from its own enrolment, the weights and poses
// started from the prompts and the true wearing of its neutral, with the evidence test
// (ExampleRiggingOptions::shrink_to_evidence, the default: 2 bands, the floor the neutral
// examples' median): the refinement should keep it. Measured (seed 5001/5002, 5 alternations,
// the rests rigged as neutral examples): B off its truth by 0.042 of itself (0.063 along the
// normals), b0 by 0.115 mm along the normals, the examples' weights RMSE 0.017 -> 0.021. b0's
// error alternates from one alternation to the next (0.120, 0.049, 0.123, 0.039, 0.115 mm: not
// explained). With the floor the largest of the neutral examples' (the rule before session 8)
// b0 read 0.056 mm and B 0.036 (0.059); without the test (every correction kept whole) 0.079
// (0.188), 0.193 mm and 0.036, and tracking a performance with that model read RMSE 0.1256
// against the exact model's 0.1147. b0's bound sits between the two rules.
TEST(ExampleRiggingTruth, AnExactModelStaysNearlyExact) {
  const FaceModel person = MakeAvatar(Generic(), 5001, /*transfer_expressions=*/true);
  const OwnEnrolment e = EnrolOwnPerson(person);
  ExampleRiggingOptions options;
  options.shrink_to_evidence = true;
  const RigRun run =
      Rig(person, e.pose, person, e.pose, e.examples, e.performed, e.k, options, "exact");
  ASSERT_EQ(run.per_alternation.size(), 6u);
  const TruthError& first = run.per_alternation.front();
  const TruthError& last = run.per_alternation.back();
  EXPECT_LT(first.b_mean, 1e-6);  // Alternation 0 measures the model as given.
  EXPECT_LT(last.b_mean, 0.06);
  EXPECT_LT(last.b_normal_mean, 0.09);
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
    EXPECT_LT(last.b_normal[c], 0.2) << kChannels[c].name;
  EXPECT_LT(last.b0_normal_m, 1.5e-4);
  EXPECT_LT(last.weights_rmse, first.weights_rmse + 0.012);
}

// The same enrolment with one expression of the start model wrong in a known, smooth way: the
// person's mouthSmileLeft at (1 - 0.8 g) of itself, g a Gaussian (sigma 15 mm) about the middle of
// what it moves. The evidence test should keep what the examples show beyond their floor: that
// channel's error falls, and the exact channels stay nearly exact. Measured (2 bands, the floor
// the neutral examples' median): along the normals 0.264 -> 0.167 of itself, all 20 channels
// 0.067 on average (with the largest as floor 0.201 and the others 0.06; without the test 0.264
// -> 0.253 and the others 0.19: the floor learnt), so the bound on the channel is with a margin.
TEST(ExampleRiggingTruth, ASmoothErrorIsLearntAndTheExactChannelsStay) {
  const FaceModel person = MakeAvatar(Generic(), 5001, /*transfer_expressions=*/true);
  const int smile = *ChannelIndex("mouthSmileLeft");
  FaceModel start = person;
  Eigen::Vector3f centre = Eigen::Vector3f::Zero();
  float mass = 0.0f;
  for (int v = 0; v < person.neutral.vertex_count(); ++v) {
    const float m = person.expressions[smile][v].norm();
    centre += m * person.neutral.positions[v];
    mass += m;
  }
  centre /= mass;
  for (int v = 0; v < person.neutral.vertex_count(); ++v) {
    const float g =
        std::exp(-(person.neutral.positions[v] - centre).squaredNorm() / (2.0f * 0.015f * 0.015f));
    start.expressions[smile][v] *= 1.0f - 0.8f * g;
  }
  const OwnEnrolment e = EnrolOwnPerson(person);
  ExampleRiggingOptions options;
  options.shrink_to_evidence = true;
  const RigRun run =
      Rig(person, e.pose, start, e.pose, e.examples, e.performed, e.k, options, "smooth error");
  ASSERT_EQ(run.per_alternation.size(), 6u);
  const TruthError& first = run.per_alternation.front();
  const TruthError& last = run.per_alternation.back();
  std::printf("mouthSmileLeft along the normals: %.3f -> %.3f of itself\n", first.b_normal[smile],
              last.b_normal[smile]);
  EXPECT_GT(first.b_normal[smile], 0.2);
  EXPECT_LT(last.b_normal[smile], 0.85 * first.b_normal[smile]);
  double others = 0.0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c)
    if (c != smile) others += last.b_normal[c] / (kLowerChannelCount - 1);
  EXPECT_LT(others, 0.09);
}

}  // namespace
}  // namespace facecast::capture::face::rigging_test
