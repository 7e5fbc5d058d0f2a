// What the enrolment-rigging tests share (enrol_rigging_test.cc, enrol_rigging_real_test.cc):
// enrol's face path without the real-time wait, and tracking a held-out performance through the
// headset with the unrigged face, the rigged one and the person itself.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <vector>

#include "facecast/capture/face/example_rigging.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/capture/live/enrolment.h"
#include "facecast/capture/live/sources.h"

namespace facecast::capture::live::rigging_test {

using Weights = std::array<float, kChannelCount>;

// The headset camera, as `render --seed` places it but with the body and a seat offset per wearing.
inline face::SyntheticCameraOptions Headset(std::uint64_t seed) {
  face::SyntheticCameraOptions o;
  o.hmd = true;
  o.seat_mm = 3.0;
  o.seat_deg = 3.0;
  o.seed = seed;
  return o;
}

struct Score {
  double rmse = 0, neutral_max = 0;
};

// `weights` rendered of `person` through the headset (wearing `seed`): the depth of each frame
// (what depth-only tracking reads), rendered once for every face tracked on it (the camera's noise
// is drawn frame by frame from its seed: a fresh camera per face gave these same frames).
struct HeldOutFrames {
  face::CameraIntrinsics intrinsics;
  std::vector<cv::Mat> depth;
};
inline HeldOutFrames RenderHeldOut(const face::FaceModel& person,
                                   const std::vector<Weights>& weights, std::uint64_t seed) {
  face::SyntheticCamera camera(person, Headset(seed));
  HeldOutFrames out;
  out.intrinsics = camera.intrinsics();
  face::RgbdFrame frame;
  for (std::size_t f = 0; f < weights.size(); ++f) {
    camera.Render(weights[f], Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    out.depth.push_back(frame.depth.clone());
  }
  return out;
}

// Tracks the held-out frames with `face`, depth alone; RMSE over the 20 lower channels.
inline Score TrackHeldOut(const face::PersonalFace& face, const HeldOutFrames& frames,
                          const std::vector<Weights>& weights) {
  auto tracker = face::FaceTracker::Create(face.model, frames.intrinsics, face.camera_from_model,
                                           face::TrackerOptions{});
  EXPECT_TRUE(tracker.ok()) << tracker.message();
  Score s;
  if (!tracker.ok()) return s;
  face::RgbdFrame frame;
  face::TrackResult r;
  double sq = 0;
  int n = 0;
  std::array<double, kChannelCount> still{};
  for (std::size_t f = 0; f < weights.size(); ++f) {
    frame.depth = frames.depth[f];
    frame.time_s = f / 30.0;
    if (f == 0) (*tracker)->LockPose(frame);
    (*tracker)->Track(frame, nullptr, &r);
    const bool neutral = f < 30;  // The first second is the neutral face.
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      if (neutral) {
        still[c] += r.weights[c] / 30.0;
      } else {
        sq += std::pow(r.weights[c] - weights[f][c], 2);
        ++n;
      }
    }
  }
  s.rmse = std::sqrt(sq / std::max(n, 1));
  s.neutral_max = *std::max_element(still.begin(), still.end());
  return s;
}

// What enrol's face path keeps of the script as `simulate --live --enrolment` performs it in front
// of `camera` (1.5 s holds, the targets eased in over 0.25 s): the neutral frames to personalise
// from and each hold's example. Only the frames those use are rendered.
struct SimulatedEnrolment {
  std::vector<face::RgbdFrame> neutral;
  std::vector<HoldExample> held;
  // The renderer's camera_from_model of each hold's example (at its middle frame) and of its rest
  // (at the rest's middle frame): the truth the rigging's poses are measured against.
  std::vector<Eigen::Isometry3f> hold_truth, rest_truth;
  Eigen::Isometry3f neutral_truth = Eigen::Isometry3f::Identity();  // The neutral frames' middle.
};

// `motion` (null: a head that never moves) moves the head in front of the camera as a seated
// person's does (SeatedHeadMotion).
inline SimulatedEnrolment PerformEnrolmentScript(face::SyntheticCamera* camera,
                                                 const SeatedHeadMotion* motion = nullptr,
                                                 const HoldExampleOptions& hold_options = {}) {
  strain::EnrolmentTiming timing;
  timing.countdown_s = 0.5;
  timing.hold_s = 1.5;
  timing.rest_s = 0.5;
  const auto schedule = strain::EnrolmentSchedule(timing);
  const strain::Performance script = strain::EnrolmentPerformance(schedule, 30.0, 0.25);
  const double neutral_from = schedule[0].hold_start_s + 0.25 * timing.hold_s;
  HoldExampleCollector collector(schedule, hold_options);
  SimulatedEnrolment out;
  face::RgbdFrame frame;
  std::vector<Eigen::Isometry3f> truth(script.time_s.size(), camera->CameraFromModel());
  for (std::size_t f = 0; f < script.time_s.size(); ++f) {
    const double t = script.time_s[f];
    bool wanted = t >= neutral_from && out.neutral.size() < 10;
    for (const strain::EnrolmentStep& step : schedule) {
      const auto [from, to] = HoldExampleWindow(step, hold_options);
      const auto [rest_from, rest_to] = RestExampleWindow(step);
      wanted = wanted || (t >= from && t < to) ||
               (hold_options.rest_frames > 0 && t >= rest_from && t < rest_to);
    }
    if (!wanted) continue;
    Weights w{};
    for (int c = 0; c < kChannelCount; ++c) w[c] = static_cast<float>(script.face[f](c));
    const Eigen::Isometry3f head = motion ? motion->At(t, w) : Eigen::Isometry3f::Identity();
    truth[f] = camera->CameraFromModel() * head;
    camera->Render(w, head, t, &frame);
    if (t >= neutral_from && out.neutral.size() < 10) {
      out.neutral.push_back(face::RgbdFrame{frame.depth.clone(), cv::Mat(), t});
      if (out.neutral.size() == 5) out.neutral_truth = truth[f];
    }
    collector.Add(frame.depth, t, static_cast<int>(f));
  }
  out.held = collector.Finish();
  EXPECT_EQ(out.held.size(), schedule.size());
  for (const HoldExample& h : out.held) {
    out.hold_truth.push_back(truth[static_cast<std::size_t>((h.first_frame + h.last_frame) / 2)]);
    out.rest_truth.push_back(h.rest_first >= 0
                                 ? truth[static_cast<std::size_t>((h.rest_first + h.rest_last) / 2)]
                                 : camera->CameraFromModel());
  }
  return out;
}

// RMS over `model`'s vertices that `truth` shows the camera (facing it, not the mouth's inside nor
// the eyes) of how far `estimate` puts them from where `truth` does, metres.
inline double PoseErrorM(const face::FaceModel& model, const Eigen::Isometry3f& estimate,
                         const Eigen::Isometry3f& truth) {
  double sum = 0.0;
  int n = 0;
  for (int v = 0; v < model.neutral.vertex_count(); ++v) {
    if (model.parts[v] == face::VertexPart::kMouthInterior ||
        model.parts[v] == face::VertexPart::kEye)
      continue;
    const Eigen::Vector3f p = truth * model.neutral.positions[v];
    const Eigen::Vector3f nn = truth.linear() * model.neutral.normals[v];
    if (p.z() <= 0.0f || -nn.dot(p.normalized()) < 0.2f) continue;
    sum += (estimate * model.neutral.positions[v] - p).squaredNorm();
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) : 0.0;
}

// How enrol's rigging is set up for a measurement: the head moving or not, each hold's rest kept
// or not, and how the rest sets the hold's pose.
struct EnrolmentRigVariant {
  bool head_moves = true;
  bool rests = true;
  double rest_prior_deg = kOutsideRestPriorDeg;  // Both 0: the rest's pose held (the headset's).
  double rest_prior_mm = kOutsideRestPriorMm;
  int iterations = face::ExampleRiggingOptions{}.iterations;
};

struct EnrolmentRig {
  Score unrigged, rigged, true_rig;
  double residual_before = 0, residual_after = 0, b0_moved = 0, cpu_s = 0, personalize_cpu_s = 0;
  // The holds' poses as rigged against the renderer's (RMS over the holds of PoseErrorM), and
  // how far the head moved between each rest and its hold (the same measure, truth against truth).
  double hold_pose_mm = 0, rest_to_hold_mm = 0;
  std::size_t examples = 0;
  bool ok = false;
};

// enrol's face path without the real-time wait: `person` in front of the outside camera performs
// the script (as `simulate --live --enrolment` does: the targets eased in and out), the neutral
// frames personalise the generic face (PersonalizeFromOutside), each hold's steady frames become an
// example (HoldExampleCollector), RigEnrolment rigs; then `performance` through the headset
// (another wearing) is tracked with the unrigged, the rigged face and `person` itself.
// The simulated enrolment as `person` performs it in front of the outside camera (the head moving
// with `head_moves`, the rests kept with `rests`), and its personalisation: what the rigging
// variants of one measurement share.
struct PreparedEnrolment {
  SimulatedEnrolment script;
  Result<OutsideFace> personal = Status::Error("not personalised");
  face::CameraIntrinsics intrinsics;
  double personalize_cpu_s = 0;
};
inline PreparedEnrolment PrepareEnrolment(const face::FaceModel& person, std::uint64_t camera_seed,
                                          bool head_moves, bool rests) {
  PreparedEnrolment out;
  const face::FaceModel generic = face::GenerateFaceModel();
  face::SyntheticCamera camera(person, OutsideCameraOptions(camera_seed));
  const SeatedHeadMotion motion(camera.head_frame(), camera_seed);
  HoldExampleOptions hold_options;
  if (!rests) hold_options.rest_frames = 0;
  out.script = PerformEnrolmentScript(&camera, head_moves ? &motion : nullptr, hold_options);
  out.intrinsics = camera.intrinsics();
  const std::clock_t personalize_start = std::clock();
  out.personal = PersonalizeFromOutside(generic, out.script.neutral, out.intrinsics, {});
  out.personalize_cpu_s = static_cast<double>(std::clock() - personalize_start) / CLOCKS_PER_SEC;
  EXPECT_TRUE(out.personal.ok()) << out.personal.message();
  return out;
}

// RigEnrolment on a prepared enrolment as `variant` says, and the figures (EnrolmentRig).
inline EnrolmentRig RigPreparedEnrolment(const face::FaceModel& person,
                                         const PreparedEnrolment& prepared,
                                         const std::vector<Weights>& performance,
                                         std::uint64_t headset_seed, bool with_true_rig,
                                         const EnrolmentRigVariant& variant) {
  EnrolmentRig out;
  if (!prepared.personal.ok()) return out;
  const OutsideFace& personal = *prepared.personal;
  const SimulatedEnrolment& script = prepared.script;
  const std::vector<HoldExample>& held = script.held;
  out.personalize_cpu_s = prepared.personalize_cpu_s;
  std::vector<face::RiggingExample> examples;
  for (const HoldExample& h : held) examples.push_back(h.example);
  face::ExampleRiggingOptions ro = OutsideRiggingOptions();  // As enrol rigs.
  ro.rest_prior_deg = variant.rest_prior_deg;
  ro.rest_prior_mm = variant.rest_prior_mm;
  ro.iterations = variant.iterations;
  const std::clock_t start = std::clock();
  auto rigged = RigEnrolment(personal, examples, face::MedianDepthImage(script.neutral),
                             prepared.intrinsics, ro);
  out.cpu_s = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
  EXPECT_TRUE(rigged.ok()) << rigged.message();
  if (!rigged.ok()) return out;
  const face::ExampleRiggingResult& r = rigged->details;
  // The rigged face is still the head-mounted camera's FACE.model.
  EXPECT_TRUE(rigged->face.camera_from_model.isApprox(personal.face.camera_from_model));
  EXPECT_EQ(rigged->examples, held.size() + 1);
  out.examples = rigged->examples;
  out.residual_before = r.residual_m.front();
  out.residual_after = r.residual_m.back();
  out.b0_moved = r.neutral_correction_rms_m;
  // The personal model's frame is the personalisation's (its fitted identity may sit a little
  // off the person's): each hold's truth is taken relative to the personalisation's neutral,
  // whose pose (the last example's) is where the personal model has the person.
  double pose2 = 0, moved2 = 0;
  const Eigen::Isometry3f frame = script.neutral_truth.inverse() * r.poses[held.size()];
  for (std::size_t e = 0; e < held.size(); ++e) {
    pose2 += std::pow(PoseErrorM(person, r.poses[e], script.hold_truth[e] * frame), 2);
    moved2 += std::pow(PoseErrorM(person, script.rest_truth[e], script.hold_truth[e]), 2);
  }
  out.hold_pose_mm = 1000 * std::sqrt(pose2 / static_cast<double>(held.size()));
  out.rest_to_hold_mm = 1000 * std::sqrt(moved2 / static_cast<double>(held.size()));
  const HeldOutFrames held_out = RenderHeldOut(person, performance, headset_seed);
  out.unrigged = TrackHeldOut(personal.face, held_out, performance);
  out.rigged = TrackHeldOut(rigged->face, held_out, performance);
  if (with_true_rig) {
    face::PersonalFace truth;
    truth.model = person;
    truth.camera_from_model = face::NominalCameraFromModel(person);
    out.true_rig = TrackHeldOut(truth, held_out, performance);
  }
  out.ok = true;
  return out;
}

inline EnrolmentRig MeasureEnrolmentRig(const face::FaceModel& person, std::uint64_t camera_seed,
                                        const std::vector<Weights>& performance,
                                        std::uint64_t headset_seed, bool with_true_rig = true,
                                        const EnrolmentRigVariant& variant = {}) {
  const PreparedEnrolment prepared =
      PrepareEnrolment(person, camera_seed, variant.head_moves, variant.rests);
  return RigPreparedEnrolment(person, prepared, performance, headset_seed, with_true_rig, variant);
}

inline void Print(const char* who, const EnrolmentRig& m) {
  std::printf(
      "%s from the outside camera: personalised in %.1f s CPU; %zu examples, residual %.3f -> "
      "%.3f mm (%.1f s CPU), b0 moved %.3f mm; held-out performance through the headset: RMSE "
      "%.4f unrigged -> %.4f rigged; neutral largest %.3f -> %.3f\n",
      who, m.personalize_cpu_s, m.examples, 1000 * m.residual_before, 1000 * m.residual_after,
      m.cpu_s, 1000 * m.b0_moved, m.unrigged.rmse, m.rigged.rmse, m.unrigged.neutral_max,
      m.rigged.neutral_max);
  std::printf(
      "  the holds' poses %.3f mm RMS from the renderer's (the head moved %.3f mm RMS "
      "between each rest and its hold)\n",
      m.hold_pose_mm, m.rest_to_hold_mm);
  if (m.true_rig.rmse > 0)
    std::printf("  the person itself as the model (true rig): RMSE %.4f, neutral largest %.3f\n",
                m.true_rig.rmse, m.true_rig.neutral_max);
}

}  // namespace facecast::capture::live::rigging_test
