// The live loop of `facecast-capture run`: from the sensors to the session, one thread per job.
//
//   strain thread   strain::StrainInput::Receive -> health -> OnlineMapper::Map(s, latest b) ->
//   mapped camera thread   RgbdSource::Next -> lip landmarks -> FaceTracker::Track -> latest b pose
//   thread     PoseSource::Receive -> latest head pose (when --pose is given) publish thread  every
//   1/rate: latest mapped sample + latest pose -> FramePublisher::Publish
//
// Each hand-over is a Seqlock (seqlock.h): the writer never waits and nothing is allocated per
// frame (tests/capture_live prove it with the counting allocator) except while recording
// (--record appends to growing buffers and encodes PNGs).
//
// Health goes into every frame (flags and confidence, shared/frame.h):
//   kUpperFaceNoContact  a gauge at the ADC rail, or no strain sample for health.strain_timeout
//   kLowerFaceLost       tracker confidence below health.min_tracking_confidence, a camera error,
//                        or no camera frame for health.camera_timeout
//   kLipsNotFound        no lip regressor, its confidence below kMinLipConfidence (the lips
//                        hidden or unrecognisable: the frame is fitted without them), or its
//                        landmarks' reprojection RMS above health.max_landmark_rms_px (the lower
//                        face then rests on depth alone)
//   kHeadPoseLost        no --pose, or no pose datagram for health.pose_timeout (pose = identity
//                        until one arrives, then the last one is held)
//   kCalibrating         while --calibrate records
// confidence = min(upper, lower) x calibration factor: upper = fraction of gauges off the rail (0
// when the stream stalls), lower = the tracker's confidence (0 when lost); the calibration factor
// is health.uncalibrated_factor when there is no calibration or it has gone stale (the wire has no
// flag bit for that; stderr says it). Stale: the running mean (time constant health.stale_window_s)
// of log p_GMM(H.z + h) falls more than health.stale_margin below what the calibration itself
// reached.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "facecast/capture/face/lip_regressor.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/live/seqlock.h"
#include "facecast/capture/live/sources.h"
#include "facecast/capture/strain/pipeline.h"
#include "facecast/capture/strain/strain_input.h"
#include "facecast/shared/frame.h"

namespace facecast::capture::live {

struct HealthOptions {
  double min_tracking_confidence = 0.2;
  double max_landmark_rms_px = 6.0;
  double uncalibrated_factor = 0.6;
  // Per-frame log-likelihood (nats) below the calibration's own. The mixture models the sharp poses
  // of the calibration sequence, so free expression already sits far below it: on the simulator
  // (tests/capture_live) a calibrated wearing's free performance runs at about -290 against the
  // sequence's +6, the same calibration on another wearing at about -28000.
  double stale_margin = 2000.0;
  double stale_window_s = 3.0;
  double strain_timeout_s = 0.2;
  double camera_timeout_s = 0.5;
  double pose_timeout_s = 0.5;
};

struct MappedSample;

// Where published frames go: the client library in `run`, a recorder in tests, a timing probe in
// the latency benchmark (`source` is the mapped sample the frame carries).
class FramePublisher {
 public:
  virtual ~FramePublisher() = default;
  // False when not connected (counted).
  virtual bool Publish(const Frame& frame, const MappedSample& source) = 0;
  // What the once-a-second status line adds for this publisher (", vrchat-out ... OSC messages"),
  // written into `out` without allocating; its length. From the publish thread.
  virtual std::size_t StatusNote(std::span<char> out) {
    (void)out;
    return 0;
  }
};

struct LiveOptions {
  double publish_rate_hz = 60;
  bool simulated = false;  // kSimulated in every frame (the simulated headset).
  HealthOptions health;
  bool quiet = false;  // No once-a-second status line.
  std::FILE* log = stderr;
  std::filesystem::path record_dir;  // Empty: no recording.
  double nominal_strain_rate_hz = 100;
};

struct LiveInputs {
  strain::UserModel model;
  std::optional<strain::WearingCalibration> calibration;
  std::unique_ptr<strain::StrainInput> strain;  // udp:// or serial: (strain/strain_input.h)
  std::unique_ptr<face::RgbdSource> rgbd;
  face::PersonalFace face;
  std::unique_ptr<face::LipRegressor> lips;  // May be null: depth only, kLipsNotFound.
  std::unique_ptr<PoseSource> pose;          // May be null: identity pose, kHeadPoseLost.
  FramePublisher* publisher = nullptr;       // Required; outlives the session.
};

// What the strain thread hands to the publisher (one mapped strain sample).
struct MappedSample {
  std::uint32_t strain_sequence = 0;
  std::uint64_t device_time_us = 0;
  std::int64_t arrival_ns = 0;  // Steady clock.
  std::int64_t mapped_ns = 0;
  std::int64_t camera_ns = 0;   // When the camera frame whose b was used entered (0: none yet).
  std::int64_t tracked_ns = 0;  // When that frame's tracking finished.
  std::array<float, kChannelCount> weights{};
  std::uint8_t flags = 0;  // Upper-face / lower-face / lips bits as of this sample.
  float upper_confidence = 0;
  float lower_confidence = 0;
  float calibration_factor = 1;
  double log_likelihood = 0;  // Running mean of log p_GMM(H.z + h).
  bool calibration_stale = false;
};

struct TrackerState {
  std::array<double, kLowerChannelCount> b{};
  double confidence = 0;
  double landmark_rms_px = 0;
  bool lips_found = false;
  bool ok = false;              // The last frame tracked (no camera error).
  std::int64_t entered_ns = 0;  // Steady clock: when the frame came out of the source.
  std::int64_t frame_ns = 0;    // Steady clock: when the frame was tracked.
  std::int64_t track_ns = 0;    // Tracking time of that frame.
};

struct LiveSummary {
  std::uint64_t strain_samples = 0;
  std::uint64_t camera_frames = 0;
  std::uint64_t camera_errors = 0;
  std::uint64_t pose_samples = 0;
  std::uint64_t published = 0;
  std::uint64_t not_connected = 0;
  strain::ReceiverStats strain;
  // Strain arrival -> Publish() returned, over published frames of a new strain sample (µs).
  double latency_p50_us = 0, latency_p99_us = 0, latency_max_us = 0;
};

class LiveSession {
 public:
  static Result<std::unique_ptr<LiveSession>> Start(LiveInputs inputs, const LiveOptions& options);
  ~LiveSession();  // Stops.
  LiveSession(const LiveSession&) = delete;
  LiveSession& operator=(const LiveSession&) = delete;

  // Records the strain stream until `samples` have arrived (or `timeout`), frames flagged
  // kCalibrating meanwhile; the result is a recording of t and s0..s7 (what `calibrate` reads).
  // `cancel` (may be null) ends it early with an error (SIGINT during --calibrate).
  Result<strain::Recording> RecordCalibration(std::size_t samples,
                                              std::chrono::milliseconds timeout,
                                              const std::atomic<bool>* cancel = nullptr);
  // Samples RecordCalibration has taken so far (any thread).
  std::size_t calibration_samples() const;
  // Switches the mapping to a new calibration (after --calibrate's fit).
  void SetCalibration(const strain::WearingCalibration& calibration);

  MappedSample Latest() const;
  TrackerState LatestTracking() const;
  LiveSummary Summary() const;  // So far.

  // Stops every thread and writes the recording (if any). Idempotent.
  Status Stop();

 private:
  struct Impl;
  explicit LiveSession(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::capture::live
