#include "facecast/capture/live/enrolment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <mutex>
#include <thread>

#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/shared/clock.h"
#include "facecast/shared/files.h"

namespace facecast::capture::live {

// ---- Personalisation from the outside camera ----------------------------------------------------

Result<OutsideFace> PersonalizeFromOutside(const face::FaceModel& generic,
                                           const std::vector<face::RgbdFrame>& neutral,
                                           const face::CameraIntrinsics& k,
                                           const OutsidePersonalizeOptions& options) {
  if (neutral.empty()) return Status::Error("no neutral camera frame to personalise from");
  const std::vector<Eigen::Vector3d> all = face::DepthPoints(neutral, k, options.depth_stride);
  // The nose tip: the nearest surface in the middle half of the image (the person faces the
  // camera, centred). The 0.2nd percentile of depth, not the minimum, so that noise does not win.
  std::vector<double> near;
  for (const Eigen::Vector3d& p : all) {
    const double u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
    if (u > 0.25 * k.width && u < 0.75 * k.width && v > 0.2 * k.height && v < 0.8 * k.height)
      near.push_back(p.z());
  }
  if (near.size() < 200)
    return Status::Error("no depth near the middle of the image (" + std::to_string(near.size()) +
                         " points): sit facing the camera, your face in the middle of its view, "
                         "about " +
                         std::to_string(static_cast<int>(options.camera_distance_m * 100)) +
                         " cm away");
  std::nth_element(near.begin(), near.begin() + static_cast<long>(near.size() / 500), near.end());
  const double tip_z = near[near.size() / 500];
  Eigen::Vector3d tip = Eigen::Vector3d::Zero();
  int count = 0;
  for (const Eigen::Vector3d& p : all) {
    if (p.z() > tip_z + 0.004) continue;
    const double u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
    if (u > 0.25 * k.width && u < 0.75 * k.width && v > 0.2 * k.height && v < 0.8 * k.height) {
      tip += p;
      ++count;
    }
  }
  tip /= std::max(count, 1);
  // The guessed outside pose: the nominal one at the given distance, moved so that the model's nose
  // tip lands where the depth has it.
  const face::HeadFrame head = face::FindHeadFrame(generic);
  Eigen::Isometry3f guess = face::NominalCameraFromHead(head, options.camera_distance_m);
  const Eigen::Vector3f model_tip = guess * (head.model_from_head * head.nose_tip_head);
  Eigen::Isometry3f shift = Eigen::Isometry3f::Identity();
  shift.translation() = tip.cast<float>() - model_tip;
  guess = shift * guess;
  const Eigen::Vector3f mouth = guess * head.model_from_head.translation();
  // Into the head-mounted camera's place: q = N * G^-1 * p.
  const Eigen::Isometry3f nominal = face::NominalCameraFromHead(head);
  const Eigen::Isometry3d to_nominal = (nominal * guess.inverse()).cast<double>();
  std::vector<Eigen::Vector3d> points;
  points.reserve(all.size());
  for (const Eigen::Vector3d& p : all)
    if ((p.cast<float>() - mouth).norm() < options.crop_radius_m) points.push_back(to_nominal * p);
  face::PersonalizeOptions po = options.personalize;
  po.rim_margin_m = -1.0;  // No headset in view.
  Result<face::PersonalizeResult> result = face::Personalize(generic, points, po);
  if (!result.ok())
    return Status::Error("personalisation from the outside camera: " + result.message());
  OutsideFace out;
  out.details = *result;
  out.face = result->face;
  out.depth_points = points.size();
  out.nose_tip_camera = tip.cast<float>();
  // Back to the outside camera: camera_from_model = G * N^-1 * C (C fitted in the nominal place).
  out.outside_camera_from_model = guess * nominal.inverse() * result->face.camera_from_model;
  out.face.camera_from_model = face::NominalCameraFromModel(out.face.model);
  return out;
}

// ---- The holds as rigging examples --------------------------------------------------------------

face::ExamplePrompt EnrolmentRigPrompt(const strain::EnrolmentExpression& expression) {
  face::ExamplePrompt p;
  p.name = std::string(expression.name);
  const strain::FaceVector v = expression.Vector();
  for (int c = 0; c < kChannelCount; ++c) p.weights[c] = static_cast<float>(v(c));
  return p;
}

bool HoldExampleOptions::IsValid(std::string* why) const {
  if (!(settle_fraction >= 0 && settle_fraction < 1)) {
    *why = "settle_fraction must be in [0, 1)";
    return false;
  }
  if (max_frames < 1 || max_frames > 300) {
    *why = "max_frames must be in [1, 300]";
    return false;
  }
  if (rest_frames < 0 || rest_frames > 300) {
    *why = "rest_frames must be in [0, 300]";
    return false;
  }
  return true;
}

std::pair<double, double> HoldExampleWindow(const strain::EnrolmentStep& step,
                                            const HoldExampleOptions& options) {
  return {step.hold_start_s + options.settle_fraction * (step.hold_end_s - step.hold_start_s),
          step.hold_end_s};
}

std::pair<double, double> RestExampleWindow(const strain::EnrolmentStep& step) {
  return {step.countdown_start_s, step.hold_start_s};
}

HoldExampleCollector::HoldExampleCollector(std::vector<strain::EnrolmentStep> schedule,
                                           HoldExampleOptions options)
    : schedule_(std::move(schedule)),
      options_(options),
      frames_(static_cast<std::size_t>(std::max(options.max_frames, 0))),
      rest_ring_(static_cast<std::size_t>(std::max(options.rest_frames, 0))) {}

namespace {

// `frame`'s depth into `slot`, in the buffer the slot already has (a camera frame allocates
// nothing once every slot has held one).
void Keep(const cv::Mat& depth, double clock_s, face::RgbdFrame* slot) {
  depth.copyTo(slot->depth);
  slot->time_s = clock_s;
}

// The per-pixel median of `frames`' first `count` (their order does not matter to it).
cv::Mat MedianOfFirst(const std::vector<face::RgbdFrame>& frames, int count) {
  if (count == static_cast<int>(frames.size())) return face::MedianDepthImage(frames);
  return face::MedianDepthImage({frames.begin(), frames.begin() + count});
}

}  // namespace

void HoldExampleCollector::Close() {
  if (step_ >= 0 && held_ > 0) {
    HoldExample h;
    h.step = step_;
    h.first_frame = first_frame_;
    h.last_frame = last_frame_;
    const auto& expression = strain::EnrolmentExpressions()[static_cast<std::size_t>(
        schedule_[static_cast<std::size_t>(step_)].expression)];
    const face::ExamplePrompt prompt = EnrolmentRigPrompt(expression);
    h.example.name = prompt.name;
    h.example.prompt = prompt.weights;
    h.example.depth = MedianOfFirst(frames_, held_);
    if (rest_depth_step_ == step_ && !rest_depth_.empty()) {
      h.example.rest_depth = rest_depth_;
      h.rest_first = rest_depth_first_;
      h.rest_last = rest_depth_last_;
    }
    done_.push_back(std::move(h));
  }
  held_ = 0;
}

// The countdown's frames so far as step `step`'s rest (their median), when its hold begins.
void HoldExampleCollector::TakeRest(int step) {
  if (rest_step_ != step || rest_count_ == 0) return;
  const int n = std::min(rest_count_, options_.rest_frames);
  rest_depth_ = MedianOfFirst(rest_ring_, n);
  rest_depth_step_ = step;
  rest_depth_last_ = rest_last_;
  rest_depth_first_ = rest_last_ - n + 1;
  rest_count_ = 0;
  rest_step_ = -1;
}

void HoldExampleCollector::Add(const cv::Mat& depth, double clock_s, int frame_number) {
  int in = -1, rest = -1;
  for (std::size_t i = 0; i < schedule_.size(); ++i) {
    const auto [from, to] = HoldExampleWindow(schedule_[i], options_);
    if (clock_s >= from && clock_s < to) in = static_cast<int>(i);
    const auto [rest_from, rest_to] = RestExampleWindow(schedule_[i]);
    if (clock_s >= rest_from && clock_s < rest_to) rest = static_cast<int>(i);
  }
  if (options_.rest_frames > 0) {
    if (rest >= 0) {
      // The countdown: its last rest_frames consecutive frames (a gap starts them again).
      // The ring's slots are overwritten oldest first.
      if (rest != rest_step_ || (rest_count_ > 0 && frame_number != rest_last_ + 1))
        rest_count_ = 0;
      rest_step_ = rest;
      rest_last_ = frame_number;
      Keep(depth, clock_s,
           &rest_ring_[static_cast<std::size_t>(rest_count_ % options_.rest_frames)]);
      ++rest_count_;
    } else if (rest_step_ >= 0) {
      TakeRest(rest_step_);  // The countdown is over: its hold (if any frame of it comes) follows.
    }
  }
  if (in != step_ || (held_ > 0 && frame_number != last_frame_ + 1)) {
    // A new hold, the end of one, or a gap in the frames: the example so far is complete (after a
    // gap, the hold's example is what came before it: one range of frames).
    Close();
    step_ = in;
  }
  if (step_ < 0 || held_ >= options_.max_frames) return;
  if (!done_.empty() && done_.back().step == step_) return;  // This hold's example is done.
  if (held_ == 0) first_frame_ = frame_number;
  last_frame_ = frame_number;
  Keep(depth, clock_s, &frames_[static_cast<std::size_t>(held_++)]);
}

std::vector<HoldExample> HoldExampleCollector::Finish() {
  Close();
  step_ = -1;
  return std::move(done_);
}

Status SaveHoldPrompts(const std::filesystem::path& path,
                       const std::vector<HoldExample>& examples) {
  std::vector<face::PromptedFrames> rows;
  rows.reserve(examples.size());
  for (const HoldExample& h : examples) {
    rows.push_back({h.first_frame,
                    h.last_frame,
                    {h.example.name, h.example.prompt},
                    h.rest_first,
                    h.rest_last});
  }
  return face::SavePromptsCsv(path, rows);
}

face::ExampleRiggingOptions OutsideRiggingOptions() {
  face::ExampleRiggingOptions o;
  o.smoothness = kOutsideRigSmoothness;
  o.hold_upper_at_prompt = true;
  o.rest_prior_deg = kOutsideRestPriorDeg;
  o.rest_prior_mm = kOutsideRestPriorMm;
  return o;
}

namespace {

// The personalisation's own neutral frames (their median depth) as one more, neutral, example.
void AddNeutralExample(const cv::Mat& neutral_depth, std::vector<face::RiggingExample>* examples) {
  if (neutral_depth.empty()) return;
  face::RiggingExample neutral;
  neutral.name = "neutral (personalisation)";
  neutral.depth = neutral_depth;
  examples->push_back(std::move(neutral));
}

}  // namespace

Result<RiggedEnrolment> RigEnrolment(const OutsideFace& face,
                                     std::vector<face::RiggingExample> examples,
                                     const cv::Mat& neutral_depth, const face::CameraIntrinsics& k,
                                     face::ExampleRiggingOptions options) {
  if (examples.empty()) return Status::Error("example rigging: no hold gave an example");
  AddNeutralExample(neutral_depth, &examples);
  options.hold_upper_at_prompt = true;
  RiggedEnrolment out;
  out.face = face.face;
  out.examples = examples.size();
  Result<face::ExampleRiggingResult> rig =
      face::RigFromExamples(k, examples, face.outside_camera_from_model, options, &out.face.model);
  if (!rig.ok()) return Status::Error("example rigging: " + rig.message());
  out.details = std::move(*rig);
  return out;
}

face::TrackerOptions OutsideTrackerOptions() {
  face::TrackerOptions o;
  o.full_face = true;
  o.pose_memory_frames = kOutsidePoseMemoryFrames;
  return o;
}

// ---- The live capture ---------------------------------------------------------------------------

namespace {
// The face's projection in the camera (its neutral, at `pose`), grown by a fifth of its size on
// every side (the head moves a little while the person follows the prompts), within the image.
cv::Rect FaceBox(const face::FaceModel& model, const Eigen::Isometry3f& pose,
                 const face::CameraIntrinsics& k) {
  float u0 = 1e9f, v0 = 1e9f, u1 = -1e9f, v1 = -1e9f;
  for (const Eigen::Vector3f& x : model.neutral.positions) {
    const Eigen::Vector3f p = pose * x;
    if (p.z() <= 0.01f) continue;
    const float u = static_cast<float>(k.fx * p.x() / p.z() + k.cx);
    const float v = static_cast<float>(k.fy * p.y() / p.z() + k.cy);
    u0 = std::min(u0, u);
    u1 = std::max(u1, u);
    v0 = std::min(v0, v);
    v1 = std::max(v1, v);
  }
  if (u1 < u0) return {};
  const float mu = 0.2f * (u1 - u0), mv = 0.2f * (v1 - v0);
  const cv::Rect box(
      cv::Point(static_cast<int>(std::floor(u0 - mu)), static_cast<int>(std::floor(v0 - mv))),
      cv::Point(static_cast<int>(std::ceil(u1 + mu)) + 1,
                static_cast<int>(std::ceil(v1 + mv)) + 1));
  return box & cv::Rect(0, 0, k.width, k.height);
}
}  // namespace

struct EnrolmentSession::Impl {
  EnrolmentInputs in;
  EnrolmentSessionOptions options;
  std::atomic<bool> stop{false};
  std::atomic<bool> finishing{false};  // Finish(), not the destructor: track what is left.
  std::vector<std::thread> threads;
  std::atomic<std::int64_t> first_arrival_ns{-1}, last_arrival_ns{-1};
  std::atomic<std::uint64_t> strain_count{0}, tracked_count{0};
  std::atomic<bool> is_personalised{false};

  mutable std::mutex mutex;  // Guards `capture` (appended by every thread) and `problem`.
  EnrolmentCapture capture;

  double ClockAt(std::int64_t ns) const {
    const std::int64_t first = first_arrival_ns.load(std::memory_order_acquire);
    return first < 0 ? -1.0 : (ns - first) * 1e-9;
  }
  void Problem(const std::string& what) {
    std::lock_guard<std::mutex> lock(mutex);
    if (capture.problem.empty()) capture.problem = what;
  }
  // The camera thread's state, and its steps: buffer frames until the face is personalised (on
  // `worker`), then track every frame: the backlog a few frames per new one (CatchUp), so that the
  // camera is read on meanwhile.
  struct Pending {
    face::RgbdFrame frame;
    double clock_s;
  };
  std::deque<Pending> pending;
  std::vector<face::RgbdFrame> neutral;
  int neutral_first_frame = -1;
  std::unique_ptr<HoldExampleCollector> examples;  // Null: no example kept.
  // The examples were handed over when the script ended (CompleteExamples): `capture` has them
  // (`examples_complete`, under the mutex, says so to other threads).
  bool examples_taken = false;
  bool examples_complete = false;
  std::thread worker;
  std::atomic<bool> worker_done{false};
  Result<OutsideFace> personalised = Status::Error("not yet");
  std::unique_ptr<face::FaceTracker> tracker;
  face::TrackResult result;
  double track_ns_sum = 0;
  bool gave_up = false;
  cv::Rect face_box;                // Set when tracking starts.
  std::size_t reference_bytes = 0;  // Of capture.reference_frames.
  void Buffer(const face::RgbdFrame& frame, double clock_s, int frame_number);
  void Keep(const face::RgbdFrame& frame, double clock_s);
  void CatchUp(std::size_t frames);
  void StartTracking();
  void Track(const face::RgbdFrame& frame, double clock_s);
  void GiveUp(const std::string& why);

  void StrainLoop();
  void CameraLoop();
  void TakeExamples();  // The camera thread, once the script is over (examples_taken).

  void PoseLoop();
};

void EnrolmentSession::Impl::StrainLoop() {
  strain::StrainSample sample;
  while (!stop.load(std::memory_order_relaxed)) {
    if (!in.strain->Receive(std::chrono::milliseconds(50), &sample)) continue;
    if (sample.late) continue;  // Its slot in time has passed; training wants a monotone clock.
    const std::int64_t ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(sample.arrival.time_since_epoch())
            .count();
    std::int64_t expected = -1;
    first_arrival_ns.compare_exchange_strong(expected, ns, std::memory_order_acq_rel);
    last_arrival_ns.store(ns, std::memory_order_release);
    {
      std::lock_guard<std::mutex> lock(mutex);
      capture.strain.push_back({sample.device_time_us * 1e-6, ns, sample.volts});
      capture.strain_stats = in.strain->stats();
    }
    strain_count.fetch_add(1, std::memory_order_relaxed);
  }
}

void EnrolmentSession::Impl::Track(const face::RgbdFrame& frame, double clock_s) {
  const std::int64_t t0 = NowNs();
  tracker->Track(frame, nullptr, &result);
  track_ns_sum += static_cast<double>(NowNs() - t0);
  TrackedRecord r;
  r.clock_s = clock_s;
  r.weights = result.weights;
  r.confidence = result.confidence;
  r.flags = result.flags;
  // The face's box of the depth, for RetrackReference after the rigging (bounded: see the cap).
  ReferenceFrame kept;
  const std::size_t bytes = static_cast<std::size_t>(face_box.area()) * sizeof(std::uint16_t);
  const bool keep = face_box.area() > 0 &&
                    reference_bytes + bytes <= options.max_reference_mb * 1024 * 1024 &&
                    frame.depth.type() == CV_16UC1 &&
                    (cv::Rect(0, 0, frame.depth.cols, frame.depth.rows) & face_box) == face_box;
  if (keep) kept = {clock_s, frame.time_s, face_box, frame.depth(face_box).clone()};
  std::lock_guard<std::mutex> lock(mutex);
  if (keep) {
    capture.reference_frames.push_back(std::move(kept));
    reference_bytes += bytes;
  } else {
    ++capture.reference_frames_dropped;
  }
  capture.frames.push_back(r);
  tracked_count.fetch_add(1, std::memory_order_relaxed);
}

void EnrolmentSession::Impl::GiveUp(const std::string& why) {
  Problem(why);
  gave_up = true;
  pending.clear();
}

void EnrolmentSession::Impl::Keep(const face::RgbdFrame& frame, double clock_s) {
  if (pending.size() < options.max_buffered_frames) {
    pending.push_back({face::RgbdFrame{frame.depth.clone(), cv::Mat(), frame.time_s}, clock_s});
  } else {
    std::lock_guard<std::mutex> lock(mutex);
    ++capture.dropped_frames;
  }
}

// Tracks up to `frames` of the backlog, oldest first (the tracker goes forward in time).
void EnrolmentSession::Impl::CatchUp(std::size_t frames) {
  for (std::size_t i = 0; i < frames && !pending.empty(); ++i) {
    Track(pending.front().frame, pending.front().clock_s);
    pending.pop_front();
  }
}

void EnrolmentSession::Impl::Buffer(const face::RgbdFrame& frame, double clock_s,
                                    int frame_number) {
  Keep(frame, clock_s);
  const bool in_window = clock_s >= options.neutral_start_s && clock_s < options.neutral_end_s;
  if (!worker.joinable() && in_window &&
      static_cast<int>(neutral.size()) < options.neutral_frames) {
    if (neutral.empty()) neutral_first_frame = frame_number;
    neutral.push_back(face::RgbdFrame{frame.depth.clone(), cv::Mat(), frame.time_s});
  }
  const bool window_over = clock_s >= options.neutral_end_s;
  if (worker.joinable()) return;
  if (static_cast<int>(neutral.size()) >= options.neutral_frames ||
      (window_over && neutral.size() >= 3)) {
    std::fprintf(options.log,
                 "enrol: personalising the face from %zu neutral frames (in the background)\n",
                 neutral.size());
    worker = std::thread([this] {
      const std::int64_t t0 = NowNs();
      personalised =
          PersonalizeFromOutside(in.generic, neutral, in.rgbd->intrinsics(), options.outside);
      std::lock_guard<std::mutex> lock(mutex);
      capture.personalize_s = (NowNs() - t0) * 1e-9;
      worker_done.store(true, std::memory_order_release);
    });
  } else if (window_over) {
    GiveUp("only " + std::to_string(neutral.size()) +
           " camera frames arrived during the neutral pose (3 needed): is the camera delivering?");
  }
}

void EnrolmentSession::Impl::StartTracking() {
  worker.join();
  if (!personalised.ok()) return GiveUp(personalised.message());
  face::TrackerOptions to = options.tracker;
  to.full_face = true;
  auto created = face::FaceTracker::Create(personalised->face.model, in.rgbd->intrinsics(),
                                           personalised->outside_camera_from_model, to);
  if (!created.ok()) return GiveUp("the full-face tracker: " + created.message());
  tracker = std::move(*created);
  face_box = FaceBox(personalised->face.model, personalised->outside_camera_from_model,
                     in.rgbd->intrinsics());
  tracker->LockPose(neutral.front());
  const face::LockSummary& lock = tracker->lock_summary();
  {
    std::lock_guard<std::mutex> guard(mutex);
    capture.face = *personalised;
    capture.lock = lock;
    capture.face_box = face_box;
  }
  is_personalised.store(true, std::memory_order_release);
  std::fprintf(options.log,
               "enrol: face personalised (residual %.2f mm); pose locked (inlier RMSE %.2f mm, "
               "confidence %.2f); tracking %zu buffered frames, %d per new frame\n",
               personalised->details.neutral_residual_m * 1000.0, lock.inlier_rmse * 1000.0,
               lock.confidence, pending.size(), options.catch_up_frames);
  if (lock.unsure)
    Problem("the camera pose lock is unsure (confidence " + std::to_string(lock.confidence) +
            "): the face is not where the camera expects it");
}

void EnrolmentSession::Impl::CameraLoop() {
  std::unique_ptr<face::SequenceWriter> writer;
  if (!options.record_dir.empty()) {
    auto created = face::SequenceWriter::Create(options.record_dir / "rgbd", in.rgbd->intrinsics());
    if (created.ok()) {
      writer = std::move(*created);
    } else {
      Problem("recording the camera: " + created.message());
    }
  }
  face::RgbdFrame frame;
  std::uint64_t errors = 0;
  int frame_number = -1;  // Of the frames after the first strain sample: the recording's numbers.
  if (!options.example_schedule.empty())
    examples = std::make_unique<HoldExampleCollector>(options.example_schedule, options.examples);
  while (!stop.load(std::memory_order_relaxed)) {
    bool end = false;
    Status s = in.rgbd->Next(&frame, &end);
    if (end) {
      std::lock_guard<std::mutex> lock(mutex);
      capture.camera_ended = true;
      if (capture.problem.empty()) capture.problem = "the RGB-D source ended";
      break;
    }
    if (!s.ok()) {
      ++errors;
      {
        std::lock_guard<std::mutex> lock(mutex);
        capture.camera_errors = errors;
      }
      if (errors <= 3 || errors % 100 == 0)
        std::fprintf(options.log, "enrol: camera frame skipped (%llu so far): %s\n",
                     static_cast<unsigned long long>(errors), s.message().c_str());
      // A camera that delivers nothing must not leave the neutral window unnoticed.
      if (!tracker && !worker.joinable() && !gave_up && neutral.size() < 3 &&
          ClockAt(NowNs()) >= options.neutral_end_s) {
        GiveUp("only " + std::to_string(neutral.size()) +
               " camera frames arrived during the neutral pose (3 needed; the camera says: " +
               s.message() + ")");
      }
      continue;
    }
    // When the frame was taken (the source's stamp, OpenRgbdSource), not when Next() returned: a
    // synthetic camera renders for milliseconds (tens beside other work), a real one delivers
    // after the exposure, and the strain samples it pairs with are timed by their arrival.
    const double clock_s = ClockAt(static_cast<std::int64_t>(std::llround(frame.time_s * 1e9)));
    if (clock_s < 0) continue;  // Before the first strain sample: not part of the enrolment.
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++capture.camera_frames;
    }
    ++frame_number;
    if (examples && !examples_taken) {
      examples->Add(frame.depth, clock_s, frame_number);
      // After the script no frame falls in a hold or its countdown: the examples are what they
      // will be at the end, and the rigging need not wait for the calibration sequence.
      if (tracker && clock_s >= options.example_schedule.back().end_s) TakeExamples();
    }
    if (writer) {
      face::RgbdFrame stamped = frame;
      stamped.time_s = clock_s;
      if (Status w = writer->Add(stamped); !w.ok()) Problem("recording the camera: " + w.message());
    }
    if (tracker && pending.empty()) {
      Track(frame, clock_s);
    } else if (tracker) {
      // Behind the backlog, in order. Tracking it all at once here would leave the camera unread
      // for as long as that takes (seconds on a loaded machine: a hole in the expressions).
      Keep(frame, clock_s);
      CatchUp(static_cast<std::size_t>(std::max(options.catch_up_frames, 2)));
    } else if (!gave_up) {
      // Not personalised yet: keep the frame (and the neutral pose's ones for the
      // personalisation) until the face is ready.
      Buffer(frame, clock_s, frame_number);
      if (worker_done.load(std::memory_order_acquire)) StartTracking();
    }
  }
  // Finished while personalising or catching up: finish both, so that every frame kept is tracked
  // (a slow machine's enrolment is late, not incomplete).
  if (finishing.load() && !tracker && !gave_up && worker.joinable()) StartTracking();
  if (finishing.load() && tracker) CatchUp(pending.size());
  if (worker.joinable()) worker.join();
  if (writer) {
    if (Status w = writer->Finish(); !w.ok()) Problem("recording the camera: " + w.message());
  }
  std::vector<HoldExample> held =
      examples && !examples_taken ? examples->Finish() : std::vector<HoldExample>{};
  cv::Mat neutral_depth = examples_taken ? cv::Mat() : face::MedianDepthImage(neutral);
  std::lock_guard<std::mutex> lock(mutex);
  if (!examples_taken) {
    capture.examples = std::move(held);
    capture.neutral_depth = std::move(neutral_depth);
  }
  capture.neutral_first_frame = neutral_first_frame;
  capture.neutral_frame_count = static_cast<int>(neutral.size());
  const std::size_t n = capture.frames.size();
  capture.tracking_ms = n > 0 ? track_ns_sum / static_cast<double>(n) * 1e-6 : 0.0;
  if (!tracker && capture.problem.empty()) {
    capture.problem = capture.camera_frames == 0
                          ? "no camera frame arrived (" + std::to_string(errors) + " errors)"
                          : "the face was never personalised: the neutral pose was not seen";
  }
}

void EnrolmentSession::Impl::TakeExamples() {
  std::vector<HoldExample> held = examples->Finish();
  cv::Mat neutral_depth = face::MedianDepthImage(neutral);
  examples_taken = true;
  std::lock_guard<std::mutex> lock(mutex);
  capture.examples = std::move(held);
  capture.neutral_depth = std::move(neutral_depth);
  examples_complete = true;
}

void EnrolmentSession::Impl::PoseLoop() {
  PoseSample sample;
  while (!stop.load(std::memory_order_relaxed)) {
    if (!in.pose->Receive(std::chrono::milliseconds(50), &sample)) continue;
    const std::int64_t ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(sample.arrival.time_since_epoch())
            .count();
    const double clock_s = ClockAt(ns);
    if (clock_s < 0) continue;
    std::lock_guard<std::mutex> lock(mutex);
    capture.poses.push_back({clock_s, sample.pose, sample.tracked});
  }
}

Result<std::unique_ptr<EnrolmentSession>> EnrolmentSession::Start(
    EnrolmentInputs inputs, const EnrolmentSessionOptions& options) {
  if (!inputs.strain || !inputs.rgbd)
    return Status::Error("enrolment needs a strain and a camera source");
  if (inputs.generic.identity.empty())
    return Status::Error(
        "the face model to personalise has no identity basis (use a generated "
        ".fcface)");
  if (!(options.neutral_end_s > options.neutral_start_s))
    return Status::Error("the neutral window is empty");
  if (std::string why; !options.examples.IsValid(&why))
    return Status::Error("the holds' examples: " + why);
  auto impl = std::make_unique<Impl>();
  impl->in = std::move(inputs);
  impl->options = options;
  if (!options.record_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(options.record_dir, ec);
    if (ec) return Status::Error(options.record_dir.string() + ": cannot create: " + ec.message());
  }
  Impl* m = impl.get();
  m->threads.emplace_back([m] { m->StrainLoop(); });
  m->threads.emplace_back([m] { m->CameraLoop(); });
  if (m->in.pose) m->threads.emplace_back([m] { m->PoseLoop(); });
  return std::unique_ptr<EnrolmentSession>(new EnrolmentSession(std::move(impl)));
}

EnrolmentSession::EnrolmentSession(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

EnrolmentSession::~EnrolmentSession() {
  impl_->stop.store(true);
  for (std::thread& t : impl_->threads)
    if (t.joinable()) t.join();
}

double EnrolmentSession::Clock() const { return impl_->ClockAt(NowNs()); }

double EnrolmentSession::StrainSilence() const {
  const std::int64_t last = impl_->last_arrival_ns.load(std::memory_order_acquire);
  return last < 0 ? -1.0 : (NowNs() - last) * 1e-9;
}

std::uint64_t EnrolmentSession::strain_samples() const { return impl_->strain_count.load(); }
std::uint64_t EnrolmentSession::tracked_frames() const { return impl_->tracked_count.load(); }
bool EnrolmentSession::personalised() const { return impl_->is_personalised.load(); }
std::string EnrolmentSession::camera_problem() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->capture.problem;
}

std::optional<EnrolmentExamples> EnrolmentSession::CompleteExamples() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (!impl_->examples_complete || !impl_->capture.face) return std::nullopt;
  return EnrolmentExamples{*impl_->capture.face, impl_->capture.examples,
                           impl_->capture.neutral_depth};
}

EnrolmentCapture EnrolmentSession::Finish() {
  impl_->finishing.store(true);
  impl_->stop.store(true);
  for (std::thread& t : impl_->threads)
    if (t.joinable()) t.join();
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return std::move(impl_->capture);
}

// ---- The upper face's reference from the person's own expressions ------------------------------

Result<face::FaceModel> RigUpperFace(const OutsideFace& face, const RiggedEnrolment& rigged,
                                     std::vector<face::RiggingExample> examples,
                                     const cv::Mat& neutral_depth, const face::CameraIntrinsics& k,
                                     face::ExampleRiggingOptions options,
                                     face::ExampleRiggingResult* details) {
  if (examples.empty()) return Status::Error("upper-face rigging: no hold gave an example");
  AddNeutralExample(neutral_depth, &examples);
  if (rigged.details.weights.size() != examples.size())
    return Status::Error("upper-face rigging: the first pass estimated " +
                         std::to_string(rigged.details.weights.size()) + " examples' weights, " +
                         std::to_string(examples.size()) + " examples given");
  // The upper channels rigged, and the lower ones but the first 8 in kChannels order (jawOpen,
  // mouthClose, ...), which are held where the first pass found them performed: RigFromExamples
  // estimates at most kLowerChannelCount weights per example.
  face::ExampleRiggingOptions second = std::move(options);
  second.rigged_channels.clear();
  for (int c = 0; c < kChannelCount; ++c)
    if (c < kUpperChannelCount || c >= kFirstLowerChannel + kUpperChannelCount)
      second.rigged_channels.push_back(c);
  for (std::size_t e = 0; e < examples.size(); ++e) {
    for (int c = kFirstLowerChannel; c < kFirstLowerChannel + kUpperChannelCount; ++c)
      examples[e].prompt[c] = rigged.details.weights[e][c];
  }
  second.hold_upper_at_prompt = true;
  // The rests start and steady the holds' poses here too, but are not rigged as neutral examples
  // again: the first pass's b0 has them, and as a second pass's neutral examples they held the
  // upper expressions' reference back (facecap_plain's range of motion: upper RMSE 0.1083 without,
  // 0.1268 with; capture/live/README.md, "The rests").
  second.rests_as_neutral_examples = false;
  face::FaceModel out = rigged.face.model;
  Result<face::ExampleRiggingResult> rig =
      face::RigFromExamples(k, examples, face.outside_camera_from_model, second, &out);
  if (!rig.ok()) return Status::Error("upper-face rigging: " + rig.message());
  if (details) *details = std::move(*rig);
  return out;
}

Result<std::vector<TrackedRecord>> RetrackReference(
    const std::vector<ReferenceFrame>& frames, const face::FaceModel& model,
    const face::CameraIntrinsics& k, const Eigen::Isometry3f& outside_pose,
    const cv::Mat& neutral_depth, face::TrackerOptions options, std::FILE* progress) {
  if (frames.empty()) return Status::Error("re-tracking: no camera frame was kept");
  options.full_face = true;
  auto created = face::FaceTracker::Create(model, k, outside_pose, options);
  if (!created.ok())
    return Status::Error("re-tracking: the full-face tracker: " + created.message());
  face::FaceTracker& tracker = **created;
  face::RgbdFrame frame;
  frame.depth = cv::Mat::zeros(k.height, k.width, CV_16UC1);
  auto fill = [&](const ReferenceFrame& r) {
    frame.depth.setTo(0);
    r.depth.copyTo(frame.depth(r.box));
    frame.time_s = r.time_s;
  };
  if (neutral_depth.empty() || neutral_depth.size() != frame.depth.size()) {
    fill(frames.front());
  } else {
    neutral_depth.copyTo(frame.depth);
  }
  const face::IcpResult icp = tracker.LockPose(frame);
  if (icp.termination == face::IcpTermination::kNoCorrespondences)
    return Status::Error("re-tracking: the face model does not overlap the neutral's depth");
  std::vector<TrackedRecord> out;
  out.reserve(frames.size());
  face::TrackResult result;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    fill(frames[i]);
    tracker.Track(frame, nullptr, &result);
    TrackedRecord r;
    r.clock_s = frames[i].clock_s;
    r.weights = result.weights;
    r.confidence = result.confidence;
    r.flags = result.flags;
    out.push_back(r);
    if (progress && (i + 1) % 500 == 0)
      std::fprintf(progress, "enrol: re-tracked %zu of %zu frames\n", i + 1, frames.size());
  }
  return out;
}

// ---- From the capture to the training data ------------------------------------------------------

Result<EnrolmentData> BuildEnrolment(const EnrolmentCapture& capture,
                                     std::span<const strain::EnrolmentStep> schedule,
                                     double sequence_end_s, const EnrolmentDataOptions& options) {
  if (schedule.empty()) return Status::Error("empty enrolment schedule");
  const double script_end = schedule.back().end_s;
  if (capture.strain.size() < 100)
    return Status::Error("only " + std::to_string(capture.strain.size()) +
                         " strain samples arrived: is the strain source sending?");
  if (capture.frames.size() < 2) {
    return Status::Error("no tracked camera frames" +
                         (capture.problem.empty() ? std::string() : ": " + capture.problem));
  }
  const std::int64_t first_ns = capture.strain.front().arrival_ns;
  const double first_device = capture.strain.front().device_s;
  EnrolmentData data;
  data.training.source = "enrolment";
  data.sequence.source = "enrolment calibration sequence";
  std::size_t script_samples = 0, f = 0;
  const auto& frames = capture.frames;
  for (const StrainRecord& s : capture.strain) {
    const double clock = (s.arrival_ns - first_ns) * 1e-9;
    const double t = s.device_s - first_device;
    if (!data.training.time_s.empty() && t <= data.training.time_s.back()) continue;
    if (!data.sequence.time_s.empty() && t <= data.sequence.time_s.back()) continue;
    if (clock >= script_end) {
      if (clock < sequence_end_s) {
        data.sequence.time_s.push_back(t);
        data.sequence.volts.push_back(s.volts);
      }
      continue;
    }
    ++script_samples;
    while (f + 1 < frames.size() && frames[f + 1].clock_s <= clock) ++f;
    if (f + 1 >= frames.size() || frames[f].clock_s > clock) continue;
    const TrackedRecord& a = frames[f];
    const TrackedRecord& b = frames[f + 1];
    if (clock - a.clock_s > options.max_gap_s || b.clock_s - clock > options.max_gap_s) continue;
    const double w = (clock - a.clock_s) / std::max(1e-9, b.clock_s - a.clock_s);
    strain::FaceVector x;
    for (int c = 0; c < kChannelCount; ++c) x(c) = (1 - w) * a.weights[c] + w * b.weights[c];
    data.training.time_s.push_back(t);
    data.training.volts.push_back(s.volts);
    data.training.face.push_back(x);
    data.training.lower.push_back(x.tail<kLowerChannelCount>());
  }
  data.covered =
      script_samples > 0 ? static_cast<double>(data.training.size()) / script_samples : 0;
  if (script_samples < 100)
    return Status::Error("the strain stream covered only " + std::to_string(script_samples) +
                         " samples of the expressions: did it stop?");
  if (data.covered < options.min_coverage) {
    char line[256];
    std::snprintf(line, sizeof line,
                  "the camera's tracked frames cover only %.0f %% of the expressions (%zu frames, "
                  "the last at %.1f s of %.1f s)",
                  100 * data.covered, frames.size(), frames.back().clock_s, script_end);
    return Status::Error(line + (capture.problem.empty() ? std::string() : ": " + capture.problem));
  }
  if (data.sequence.size() < 150)
    return Status::Error("only " + std::to_string(data.sequence.size()) +
                         " strain samples of the calibration sequence: did the strain stop?");
  // Did the face move? The tracked face over each hold, against the neutral hold.
  auto mean_over = [&](double from, double to) {
    strain::FaceVector sum = strain::FaceVector::Zero();
    int n = 0;
    for (const TrackedRecord& r : frames) {
      if (r.clock_s < from || r.clock_s >= to) continue;
      for (int c = 0; c < kChannelCount; ++c) sum(c) += r.weights[c];
      ++n;
    }
    return n > 0 ? strain::FaceVector(sum / n) : strain::FaceVector::Zero();
  };
  auto hold = [&](const strain::EnrolmentStep& s) {
    const double margin = 0.25 * (s.hold_end_s - s.hold_start_s);
    return mean_over(s.hold_start_s + margin, s.hold_end_s);
  };
  const strain::FaceVector rest = hold(schedule.front());
  int moved = 0;
  for (std::size_t i = 0; i < schedule.size(); ++i) {
    const double change = (hold(schedule[i]) - rest).cwiseAbs().maxCoeff();
    data.movement[static_cast<std::size_t>(schedule[i].expression)] = change;
    if (i > 0 && change >= options.min_movement) ++moved;
  }
  if (moved < options.min_moved_expressions) {
    return Status::Error(
        "the face hardly moved: only " + std::to_string(moved) + " of " +
        std::to_string(schedule.size() - 1) +
        " expressions changed any channel by 0.1 or more from the neutral face. Follow the "
        "prompts (make each expression clearly and hold it), and check that the camera sees "
        "the whole face");
  }
  return data;
}

}  // namespace facecast::capture::live
