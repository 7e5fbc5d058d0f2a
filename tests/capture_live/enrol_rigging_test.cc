// Example-based rigging from the enrolment (live/enrolment.h: HoldExampleCollector, RigEnrolment;
// issue 9 point 2): each hold of the script seen by the camera outside the headset becomes a
// rigging example (its steady part's median depth, the expression's targets as the prompt).
//  - The collector: which frames make each example (known frame numbers and depths), bounded,
//    and prompts.csv read back by `personalize --examples`' loader (LoadRiggingExamples) to the
//    same examples.
//  - The simulated enrolment without the real-time wait: our own avatar 7 (the project's own face,
//    expressions transferred: known synthetic truth, not a real person), rendered by the outside
//    camera as `enrol --rgbd synthetic:7` renders it, performing the script as `simulate --live
//    --enrolment` does, its head moving in front of the camera as a seated person's does
//    (SeatedHeadMotion); personalised from its neutral frames as enrol does, rigged from the holds
//    (each with its rest, the countdown before it, as the start and prior of its pose); then a
//    held-out performance through the headset tracked with the unrigged and the rigged FACE.model;
//    and each hold's pose against the renderer's, rigged as enrol does and with the rest's pose
//    held (the headset's handling, wrong here).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <random>

#include "enrol_rigging_measure.h"
#include "facecast/capture/face/example_rigging.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/capture/live/enrolment.h"
#include "facecast/capture/live/sources.h"

namespace facecast::capture::live {
namespace {

using rigging_test::EnrolmentRig;
using rigging_test::MeasureEnrolmentRig;
using rigging_test::Print;

namespace fs = std::filesystem;
using Weights = std::array<float, kChannelCount>;

strain::EnrolmentTiming ShortTiming() {
  strain::EnrolmentTiming t;
  t.countdown_s = 0.2;
  t.hold_s = 1.0;
  t.rest_s = 0.3;
  return t;
}

// A depth image whose every pixel is `value` (0 = a hole).
cv::Mat Flat(int value) { return cv::Mat(240, 320, CV_16UC1, cv::Scalar(value)); }

TEST(EnrolRigging, PromptsAreTheScriptsTargets) {
  for (const strain::EnrolmentExpression& e : strain::EnrolmentExpressions()) {
    const face::ExamplePrompt p = EnrolmentRigPrompt(e);
    EXPECT_EQ(p.name, e.name);
    const strain::FaceVector v = e.Vector();
    for (int c = 0; c < kChannelCount; ++c) EXPECT_FLOAT_EQ(p.weights[c], v(c)) << e.name;
  }
  // The neutral prompt is all 0; smile prompts both smile channels.
  const face::ExamplePrompt neutral = EnrolmentRigPrompt(strain::EnrolmentExpressions()[0]);
  for (float w : neutral.weights) EXPECT_EQ(w, 0.0f);
}

TEST(EnrolRigging, CollectorKeepsEachHoldsSteadyFramesAndTheirMedian) {
  const auto schedule = strain::EnrolmentSchedule(ShortTiming());
  HoldExampleOptions options;
  options.max_frames = 5;
  options.rest_frames = 4;  // Of the 6 frames of each countdown (0.2 s at 30 fps): the last 4.
  HoldExampleCollector collector(schedule, options);
  // 30 fps; every frame's depth is its number + 100 (so the median of a range is known), and the
  // frames of step 3's window are left out after its first two (a camera that stalls: the example
  // is those two).
  const double end = schedule.back().end_s;
  const auto [stall_from, stall_to] = HoldExampleWindow(schedule[3], options);
  int number = 0;
  int stalled_seen = 0;
  for (int k = 0; k / 30.0 < end; ++k) {
    const double t = k / 30.0;
    if (t >= stall_from && t < stall_to && stalled_seen++ >= 2) continue;
    collector.Add(Flat(100 + number), t, number);
    ++number;
  }
  const std::vector<HoldExample> examples = collector.Finish();
  ASSERT_EQ(examples.size(), schedule.size());
  for (std::size_t i = 0; i < examples.size(); ++i) {
    const HoldExample& h = examples[i];
    EXPECT_EQ(h.step, static_cast<int>(i));
    const int want = i == 3 ? 2 : options.max_frames;
    EXPECT_EQ(h.last_frame - h.first_frame + 1, want) << i;
    const int median = 100 + h.first_frame + (h.last_frame - h.first_frame + 1) / 2;
    EXPECT_EQ(h.example.depth.at<std::uint16_t>(10, 10), median) << i;
    EXPECT_EQ(
        h.example.name,
        strain::EnrolmentExpressions()[static_cast<std::size_t>(schedule[i].expression)].name);
    // The rest: the countdown's last 4 frames, their median, before the hold's.
    EXPECT_EQ(h.rest_last - h.rest_first + 1, options.rest_frames) << i;
    EXPECT_LT(h.rest_last, h.first_frame) << i;
    ASSERT_FALSE(h.example.rest_depth.empty()) << i;
    EXPECT_EQ(h.example.rest_depth.at<std::uint16_t>(10, 10), 100 + h.rest_first + 2) << i;
    if (i <= 3) {  // Numbers are still k / 30 s: the last one is the countdown's last frame.
      EXPECT_LT(h.rest_last / 30.0, schedule[i].hold_start_s) << i;
      EXPECT_GE((h.rest_last + 1) / 30.0, schedule[i].hold_start_s - 1e-9) << i;
      EXPECT_GE(h.rest_first / 30.0, schedule[i].countdown_start_s - 1e-9) << i;
    }
  }
  // rest_frames 0: no rests.
  options.rest_frames = 0;
  HoldExampleCollector without(schedule, options);
  for (int k = 0; k / 30.0 < end; ++k) without.Add(Flat(100 + k), k / 30.0, k);
  for (const HoldExample& h : without.Finish()) {
    EXPECT_EQ(h.rest_first, -1);
    EXPECT_TRUE(h.example.rest_depth.empty());
  }
  // Frames of a window: the first one is at or after its start (numbers equal k before the stall).
  EXPECT_GE(examples[1].first_frame / 30.0, HoldExampleWindow(schedule[1], options).first - 1e-9);
  EXPECT_LT((examples[1].first_frame - 1) / 30.0, HoldExampleWindow(schedule[1], options).first);
}

TEST(EnrolRigging, NoExampleIsRefused) {
  OutsideFace face;
  auto rigged = RigEnrolment(face, {}, cv::Mat(), OutsideCameraOptions(1).intrinsics, {});
  ASSERT_FALSE(rigged.ok());
  EXPECT_NE(rigged.message().find("no hold gave an example"), std::string::npos)
      << rigged.message();
}

// What `enrol --record` writes (the frames, prompts.csv) read back as `personalize --examples`
// reads it: the same examples, depth for depth and weight for weight.
TEST(EnrolRigging, PromptsCsvReadsBackAsTheSameExamples) {
  const fs::path dir =
      fs::temp_directory_path() / ("facecast_enrol_rigging_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const auto schedule = strain::EnrolmentSchedule(ShortTiming());
  face::CameraIntrinsics k = OutsideCameraOptions(1).intrinsics;
  auto writer = face::SequenceWriter::Create(dir, k);
  ASSERT_TRUE(writer.ok()) << writer.message();
  HoldExampleCollector collector(schedule, {});
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> depth(400, 600);
  int number = 0;
  // 10 fps (PNG encoding is what costs here); random depth over a patch (each example's median is
  // then a real median), a hole in it.
  for (int f = 0; f / 10.0 < schedule.back().end_s; ++f) {
    face::RgbdFrame frame;
    frame.depth = cv::Mat(k.height, k.width, CV_16UC1, cv::Scalar(500));
    for (int y = 100; y < 140; ++y)
      for (int x = 140; x < 180; ++x) frame.depth.at<std::uint16_t>(y, x) = depth(rng);
    frame.depth.at<std::uint16_t>(120, 160) = 0;
    frame.color = cv::Mat(k.height, k.width, CV_8UC3, cv::Scalar(90, 120, 160));
    frame.time_s = f / 10.0;
    ASSERT_TRUE((*writer)->Add(frame).ok());
    collector.Add(frame.depth, frame.time_s, number++);
  }
  ASSERT_TRUE((*writer)->Finish().ok());
  const std::vector<HoldExample> held = collector.Finish();
  ASSERT_EQ(held.size(), schedule.size());
  ASSERT_TRUE(SaveHoldPrompts(dir / "prompts.csv", held).ok());
  face::CameraIntrinsics read_k;
  auto loaded = face::LoadRiggingExamples(dir, &read_k);
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  ASSERT_EQ(loaded->size(), held.size());
  for (std::size_t i = 0; i < held.size(); ++i) {
    EXPECT_EQ((*loaded)[i].name, held[i].example.name);
    for (int c = 0; c < kChannelCount; ++c)
      EXPECT_EQ((*loaded)[i].prompt[c], held[i].example.prompt[c]) << i << " " << c;
    EXPECT_EQ(cv::norm((*loaded)[i].depth, held[i].example.depth, cv::NORM_INF), 0.0) << i;
    // And its rest (prompts.csv's rest_first,rest_last), the same frames' median.
    ASSERT_FALSE(held[i].example.rest_depth.empty()) << i;
    ASSERT_FALSE((*loaded)[i].rest_depth.empty()) << i;
    EXPECT_EQ(cv::norm((*loaded)[i].rest_depth, held[i].example.rest_depth, cv::NORM_INF), 0.0)
        << i;
  }
  fs::remove_all(dir);
}

// Our own avatar 7, as `enrol --rgbd synthetic:7` renders it (known synthetic truth: its
// expressions are the generic ones transferred, so the unrigged model is already nearly its own).
TEST(EnrolRigging, RiggedFromTheOutsideCameraTracksAHeldOutPerformanceNoWorse) {
  const std::uint64_t seed = 7;
  const face::FaceModel person =
      face::MakeAvatar(face::GenerateFaceModel(), seed, /*transfer_expressions=*/true);
  // A held-out performance: 1 s neutral, then 5 s of the synthetic camera's random performance.
  std::vector<Weights> performance(30, Weights{});
  const auto random = face::RandomPerformance(seed + 100, 150, 30.0);
  performance.insert(performance.end(), random.begin(), random.end());
  const EnrolmentRig m = MeasureEnrolmentRig(person, seed * 1000003 + 11, performance, seed + 200,
                                             /*with_true_rig=*/false);
  ASSERT_TRUE(m.ok);
  Print("avatar 7 (our own face)", m);
  EXPECT_LT(m.residual_after, m.residual_before);
  EXPECT_LT(m.rigged.rmse, m.unrigged.rmse + 0.005);
  EXPECT_LT(m.rigged.neutral_max, m.unrigged.neutral_max + 0.03);
  // The head moved between each rest and its hold (SeatedHeadMotion: 1.94 mm RMS here), and each
  // hold's pose still follows it: 0.19 mm from the renderer's.
  EXPECT_GT(m.rest_to_hold_mm, 1.0);
  EXPECT_LT(m.hold_pose_mm, 0.4);
}

// The headset's handling of a rest (its pose held for the hold: RiggingExample::rest_depth with
// rest_prior_* 0) is wrong in front of the outside camera, where the head moves between the two:
// each hold's pose is then off by the motion (1.87 mm, the motion 1.94 mm), against 0.19 mm with
// the rest as the start and prior of the hold's own pose (the test above). The poses are set in
// the first alternation's weight steps: no alternation of B is needed to see it.
TEST(EnrolRigging, HoldingTheRestsPoseWhenTheHeadMovesIsOffByTheMotion) {
  const std::uint64_t seed = 7;
  const face::FaceModel person =
      face::MakeAvatar(face::GenerateFaceModel(), seed, /*transfer_expressions=*/true);
  std::vector<Weights> performance(30, Weights{});
  rigging_test::EnrolmentRigVariant held;
  held.rest_prior_deg = held.rest_prior_mm = 0;
  held.iterations = 0;
  rigging_test::EnrolmentRigVariant enrol;
  enrol.iterations = 0;
  // A prior far tighter than the data (1e-3 degrees and mm) holds the pose at the rest's: the
  // prior's own terms (their signs and Jacobian) pull where they should.
  rigging_test::EnrolmentRigVariant tight = enrol;
  tight.rest_prior_deg = tight.rest_prior_mm = 1e-3;
  const rigging_test::PreparedEnrolment prepared =
      rigging_test::PrepareEnrolment(person, seed * 1000003 + 11, true, true);
  auto rig = [&](const rigging_test::EnrolmentRigVariant& v) {
    return rigging_test::RigPreparedEnrolment(person, prepared, performance, seed + 200, false, v);
  };
  const EnrolmentRig a = rig(held), b = rig(enrol), c = rig(tight);
  ASSERT_TRUE(a.ok && b.ok && c.ok);
  std::printf(
      "the holds' poses: %.3f mm held at the rest's, %.3f mm started and steadied there, "
      "%.3f mm with a prior of 1e-3 (the head moved %.3f mm)\n",
      a.hold_pose_mm, b.hold_pose_mm, c.hold_pose_mm, a.rest_to_hold_mm);
  EXPECT_GT(a.hold_pose_mm, 0.7 * a.rest_to_hold_mm);
  EXPECT_LT(b.hold_pose_mm, 0.3 * a.hold_pose_mm);
  EXPECT_NEAR(c.hold_pose_mm, a.hold_pose_mm, 0.1 * a.hold_pose_mm);
}

}  // namespace
}  // namespace facecast::capture::live
