// EnrolmentSession's camera thread on a slow machine: the frames buffered while the face is
// personalised (seconds: 3.6 s here, up to 20 s beside two CPU hogs) are tracked a few per new
// frame, so that the camera is read on meanwhile, and a session finished while the personalisation
// still runs waits for it and tracks every frame it kept. Before, the whole backlog was tracked in
// one go with the camera unread (a hole of seconds in the expressions under load: "the camera's
// tracked frames cover only 61 %"), and a personalisation finishing after the end failed the
// enrolment. Real threads, the synthetic outside camera (avatar 7 at 30 fps) and a strain source
// at 100 Hz in this process.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/live/enrolment.h"
#include "facecast/capture/live/sources.h"
#include "facecast/shared/clock.h"

namespace facecast::capture::live {
namespace {

// A strain board at 100 Hz on the steady clock.
class PacedStrain final : public strain::StrainInput {
 public:
  bool Receive(std::chrono::milliseconds timeout, strain::StrainSample* out) override {
    const auto due = start_ + std::chrono::milliseconds(10) * sequence_;
    if (due > std::chrono::steady_clock::now() + timeout) {
      std::this_thread::sleep_for(timeout);
      return false;
    }
    std::this_thread::sleep_until(due);
    out->sequence = sequence_;
    out->device_time_us = 10000ull * sequence_;
    out->arrival = std::chrono::steady_clock::now();
    out->volts = strain::GaugeVector::Constant(0.001 * (sequence_ % 100));
    out->late = false;
    ++sequence_;
    ++stats_.delivered;
    return true;
  }
  const strain::ReceiverStats& stats() const override { return stats_; }
  const std::string& description() const override { return name_; }
  bool connected() const override { return true; }

 private:
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::uint32_t sequence_ = 0;
  strain::ReceiverStats stats_;
  std::string name_ = "paced strain";
};

// The synthetic camera, noting at each Next() how many frames the session had tracked by then.
class WatchedCamera final : public face::RgbdSource {
 public:
  explicit WatchedCamera(std::unique_ptr<face::RgbdSource> inner) : inner_(std::move(inner)) {}
  const face::CameraIntrinsics& intrinsics() const override { return inner_->intrinsics(); }
  Status Next(face::RgbdFrame* frame, bool* end) override {
    if (const EnrolmentSession* s = session.load()) {
      std::lock_guard lock(mutex);
      calls.push_back({s->tracked_frames(), delivered, s->personalised()});
    }
    Status st = inner_->Next(frame, end);
    if (st.ok() && !*end) ++delivered;
    return st;
  }
  struct Call {
    std::uint64_t tracked;    // By the session, when this Next() began.
    std::uint64_t delivered;  // By this source, before it.
    bool personalised;
  };
  std::atomic<const EnrolmentSession*> session{nullptr};
  std::mutex mutex;
  std::vector<Call> calls;
  std::uint64_t delivered = 0;

 private:
  std::unique_ptr<face::RgbdSource> inner_;
};

// The synthetic camera with a slow rendering: each frame comes out `extra` after the source made
// it (a loaded machine), noting for each stamp the session's clock at that stamp.
class SlowCamera final : public face::RgbdSource {
 public:
  SlowCamera(std::unique_ptr<face::RgbdSource> inner, std::chrono::milliseconds extra)
      : inner_(std::move(inner)), extra_(extra) {}
  const face::CameraIntrinsics& intrinsics() const override { return inner_->intrinsics(); }
  Status Next(face::RgbdFrame* frame, bool* end) override {
    Status st = inner_->Next(frame, end);
    if (const EnrolmentSession* s = session.load(); s != nullptr && st.ok() && !*end) {
      const double clock_s = s->Clock(), now_s = NowSeconds();
      std::lock_guard lock(mutex);
      clock_at_stamp.push_back({frame->time_s, clock_s - (now_s - frame->time_s)});
      oldest_s = std::max(oldest_s, now_s - frame->time_s);
      if (frame->time_s > now_s) ++from_the_future;
    }
    std::this_thread::sleep_for(extra_);
    return st;
  }
  std::atomic<const EnrolmentSession*> session{nullptr};
  std::mutex mutex;
  std::vector<std::pair<double, double>> clock_at_stamp;  // (time_s, the session's clock then)
  double oldest_s = 0;      // The largest age of a frame (now less its stamp) as it came out.
  int from_the_future = 0;  // Frames stamped after they came out.

 private:
  std::unique_ptr<face::RgbdSource> inner_;
  std::chrono::milliseconds extra_;
};

template <typename Camera>
struct Started {
  std::unique_ptr<EnrolmentSession> session;
  Camera* camera = nullptr;
};

// A session on a 100 Hz strain source and the synthetic outside camera (avatar 7 at 30 fps) seen
// through a `Camera` made of it and `args` (WatchedCamera, SlowCamera), told the session once it
// runs.
template <typename Camera = WatchedCamera, typename... Args>
Started<Camera> StartSession(const EnrolmentSessionOptions& options, Args... args) {
  RgbdSpec spec;
  spec.seed = 7;
  RgbdOpenOptions open;
  open.outside = true;
  auto rgbd = OpenRgbdSource(spec, open);
  EXPECT_TRUE(rgbd.ok()) << rgbd.message();
  if (!rgbd.ok()) return {};
  auto camera = std::make_unique<Camera>(std::move(*rgbd), args...);
  Camera* seen = camera.get();
  EnrolmentInputs in;
  in.strain = std::make_unique<PacedStrain>();
  in.rgbd = std::move(camera);
  in.generic = face::GenerateFaceModel();
  auto started = EnrolmentSession::Start(std::move(in), options);
  EXPECT_TRUE(started.ok()) << started.message();
  if (!started.ok()) return {};
  seen->session.store(started->get());
  return {std::move(*started), seen};
}

EnrolmentSessionOptions Options() {
  EnrolmentSessionOptions o;
  o.neutral_start_s = 0.2;
  o.neutral_end_s = 1.0;
  o.neutral_frames = 10;
  o.tracker.max_samples = 1600;  // As enrol sets it.
  return o;
}

bool WaitUntil(const std::function<bool()>& done, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

void ExpectEveryFrameTrackedInOrder(const EnrolmentCapture& capture) {
  EXPECT_TRUE(capture.face.has_value()) << capture.problem;
  EXPECT_EQ(capture.dropped_frames, 0u);
  EXPECT_EQ(capture.frames.size(), capture.camera_frames);
  for (std::size_t i = 1; i < capture.frames.size(); ++i)
    ASSERT_GT(capture.frames[i].clock_s, capture.frames[i - 1].clock_s) << "frame " << i;
}

// Every tracked frame's depth was kept for the re-tracking (under the cap), cropped to the face's
// box: a part of the image, holding the face's depth, in the tracked frames' order.
void ExpectEveryFrameKeptInTheFaceBox(const EnrolmentCapture& capture) {
  ASSERT_EQ(capture.reference_frames.size(), capture.frames.size());
  EXPECT_EQ(capture.reference_frames_dropped, 0u);
  const cv::Rect box = capture.face_box;
  std::printf("the face's box %dx%d at (%d, %d): %zu frames kept, %.1f MB\n", box.width, box.height,
              box.x, box.y, capture.reference_frames.size(),
              box.area() * 2.0 * capture.reference_frames.size() / (1024 * 1024));
  EXPECT_GT(box.area(), 60 * 60);
  EXPECT_LT(box.area(), 320 * 240 * 3 / 4);
  for (std::size_t i = 0; i < capture.reference_frames.size(); ++i) {
    const ReferenceFrame& r = capture.reference_frames[i];
    ASSERT_EQ(r.clock_s, capture.frames[i].clock_s) << "frame " << i;
    ASSERT_EQ(r.box, box);
    ASSERT_EQ(r.depth.size(), box.size());
    ASSERT_GT(cv::countNonZero(r.depth), box.area() / 3) << "frame " << i;
  }
}

// The holds' examples are handed over as soon as the script is over and the face personalised
// (CompleteExamples: `enrol` rigs during the calibration sequence), and they are what Finish()
// hands over at the end, frame for frame and pixel for pixel; none before.
TEST(EnrolmentSession, TheExamplesAreCompleteWhenTheScriptEndsAsAtTheEnd) {
  EnrolmentSessionOptions options = Options();
  strain::EnrolmentTiming timing;
  // Long countdowns: the face is personalised (3-6 s here) well before the last hold starts, so
  // the examples are handed over at the script's end, not merely once personalised after it.
  timing.countdown_s = 5.0;
  timing.hold_s = 0.6;
  timing.rest_s = 0.3;
  options.example_schedule = strain::EnrolmentSchedule(timing);
  options.example_schedule.resize(3);  // A script of 17.7 s.
  const double script_end = options.example_schedule.back().end_s;
  Started<WatchedCamera> s = StartSession(options);
  ASSERT_TRUE(s.session);
  EXPECT_FALSE(s.session->CompleteExamples().has_value());
  std::optional<EnrolmentExamples> early;
  ASSERT_TRUE(WaitUntil(
      [&] {
        const bool before_the_end = s.session->Clock() < script_end;
        early = s.session->CompleteExamples();
        if (before_the_end) {
          EXPECT_FALSE(early.has_value());
        }
        return early.has_value();
      },
      60));
  EXPECT_GE(s.session->Clock(), script_end);
  EXPECT_LT(s.session->Clock(), script_end + 1.0);              // At the end, not later.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // Frames after the script.
  const EnrolmentCapture capture = s.session->Finish();
  ASSERT_TRUE(capture.face.has_value()) << capture.problem;
  ASSERT_EQ(early->examples.size(), 3u);
  ASSERT_EQ(capture.examples.size(), early->examples.size());
  for (std::size_t i = 0; i < early->examples.size(); ++i) {
    const HoldExample &a = early->examples[i], &b = capture.examples[i];
    EXPECT_EQ(a.step, b.step);
    EXPECT_EQ(a.first_frame, b.first_frame) << i;
    EXPECT_EQ(a.last_frame, b.last_frame) << i;
    EXPECT_EQ(a.rest_first, b.rest_first) << i;
    EXPECT_GT(a.last_frame, a.first_frame) << i;
    EXPECT_EQ(cv::norm(a.example.depth, b.example.depth, cv::NORM_INF), 0.0) << i;
    ASSERT_FALSE(a.example.rest_depth.empty()) << i;
    EXPECT_EQ(cv::norm(a.example.rest_depth, b.example.rest_depth, cv::NORM_INF), 0.0) << i;
  }
  EXPECT_EQ(cv::norm(early->neutral_depth, capture.neutral_depth, cv::NORM_INF), 0.0);
  EXPECT_TRUE(early->face.outside_camera_from_model.isApprox(
      capture.face->outside_camera_from_model, 0.0f));
}

TEST(EnrolmentSession, TheBacklogIsTrackedAFewFramesAtATimeWhileTheCameraIsReadOn) {
  const EnrolmentSessionOptions options = Options();
  Started<WatchedCamera> s = StartSession(options);
  ASSERT_TRUE(s.session);
  // Until personalised and caught up (the backlog gone), then a second more.
  ASSERT_TRUE(WaitUntil(
      [&] {
        // Caught up: the backlog (delivered less tracked) steady over the last five reads.
        std::lock_guard lock(s.camera->mutex);
        const auto& c = s.camera->calls;
        if (c.size() < 5 || !c[c.size() - 5].personalised) return false;
        for (std::size_t i = c.size() - 4; i < c.size(); ++i)
          if (c[i].delivered - c[i].tracked != c[i - 1].delivered - c[i - 1].tracked) return false;
        return true;
      },
      90))
      << "never personalised and caught up: " << s.session->camera_problem();
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const EnrolmentCapture capture = s.session->Finish();
  ExpectEveryFrameTrackedInOrder(capture);
  ExpectEveryFrameKeptInTheFaceBox(capture);

  std::lock_guard lock(s.camera->mutex);
  const auto& calls = s.camera->calls;
  std::uint64_t backlog = 0, most_between_reads = 0;
  for (std::size_t i = 1; i < calls.size(); ++i) {
    most_between_reads = std::max(most_between_reads, calls[i].tracked - calls[i - 1].tracked);
    backlog = std::max(backlog, calls[i].delivered - calls[i].tracked);
  }
  std::printf(
      "%zu camera reads, %llu frames buffered while personalising (%.1f s), at most %llu "
      "tracked between two reads\n",
      calls.size(), static_cast<unsigned long long>(backlog), capture.personalize_s,
      static_cast<unsigned long long>(most_between_reads));
  // The case in question happened: a backlog of many frames (a second of camera at least).
  EXPECT_GE(backlog, 20u);
  // And the camera was never left unread for more than catch_up_frames of tracking.
  EXPECT_LE(most_between_reads, static_cast<std::uint64_t>(options.catch_up_frames));
}

TEST(EnrolmentSession, FinishedWhilePersonalisingItWaitsAndTracksEveryFrameKept) {
  EnrolmentSessionOptions options = Options();
  options.max_reference_mb = 0;  // No frame kept for the re-tracking: each one counted.
  Started<WatchedCamera> s = StartSession(options);
  ASSERT_TRUE(s.session);
  // Just after the neutral window: the personalisation (seconds) has only begun.
  ASSERT_TRUE(WaitUntil([&] { return s.session->Clock() > 1.3; }, 60));
  const bool personalised_at_finish = s.session->personalised();
  const EnrolmentCapture capture = s.session->Finish();
  std::printf("finished at 1.3 s, %s; %llu camera frames, %zu tracked, personalised in %.1f s\n",
              personalised_at_finish ? "already personalised" : "while personalising",
              static_cast<unsigned long long>(capture.camera_frames), capture.frames.size(),
              capture.personalize_s);
  ExpectEveryFrameTrackedInOrder(capture);
  EXPECT_GT(capture.frames.size(), 10u);
  EXPECT_TRUE(capture.reference_frames.empty());
  EXPECT_EQ(capture.reference_frames_dropped, capture.frames.size());
}

// Each frame is timed when the camera took it, not when the source finished with it: on a loaded
// machine the synthetic camera's rendering takes tens of milliseconds (here 80 ms more), and the
// strain samples the frames pair with are timed by their arrival. Before, the camera thread read
// the clock after Next() returned: every frame 80 ms late here (the upper face's reference, trained
// on these pairs, lost accuracy with the machine's load: EnrolCli's RMSE 0.06-0.09 quiet, 0.144
// at 13 fps).
TEST(EnrolmentSession, EachFrameIsTimedWhenTheCameraTookItNotWhenItsRenderingEnded) {
  Started<SlowCamera> s = StartSession<SlowCamera>(Options(), std::chrono::milliseconds(80));
  ASSERT_TRUE(s.session);
  SlowCamera* slow = s.camera;
  ASSERT_TRUE(WaitUntil([&] { return s.session->tracked_frames() >= 10; }, 90))
      << "never tracked 10 frames: " << s.session->camera_problem();
  const EnrolmentCapture capture = s.session->Finish();
  ASSERT_GE(capture.reference_frames.size(), 10u);
  std::lock_guard lock(slow->mutex);
  int compared = 0;
  double worst = 0;
  for (const ReferenceFrame& r : capture.reference_frames) {
    for (const auto& [time_s, clock_s] : slow->clock_at_stamp) {
      if (time_s != r.time_s) continue;
      worst = std::max(worst, std::abs(r.clock_s - clock_s));
      ++compared;
    }
  }
  std::printf("%d tracked frames against the clock at their stamps: worst %.3f ms apart\n",
              compared, 1e3 * worst);
  EXPECT_GE(compared, 10);
  EXPECT_LT(worst, 0.001);  // Two clock reads apart, against 80 ms and more before.
  // Read 80 ms late each time, the camera gives its newest frame, not the ones missed: the stamps
  // keep up with the clock (a frame's rendering and a period at most; 0.5 s for a loaded machine).
  std::printf("the oldest frame was %.1f ms old as it came out\n", 1e3 * slow->oldest_s);
  EXPECT_EQ(slow->from_the_future, 0);
  EXPECT_LT(slow->oldest_s, 0.5);
}

}  // namespace
}  // namespace facecast::capture::live
