// Enrolment (`facecast-capture enrol`), the paper's once-per-person training, live: the display is
// off, the camera stands outside the headset and sees the whole face, the person performs the 20
// FACS-based expressions (strain/enrolment.h) and then the calibration sequence, and
//
//   strain thread   StrainInput::Receive -> every sample kept (device time, arrival, volts)
//   camera thread   RgbdSource::Next -> the neutral pose's frames -> PersonalizeFromOutside (on a
//                   worker thread; frames are buffered meanwhile) -> FaceTracker in full-face mode
//                   (all 28 channels: the live reference) on every frame (the buffered
//                   ones a few per new frame, so that the camera is read on while they are);
//                   each tracked frame's depth kept, cropped to the face's box (bounded)
//   pose thread     PoseSource::Receive -> every head pose kept
//
// EnrolmentSession::Finish() stops the threads and hands over what was captured; enrol then rigs
// the face from the holds (RigEnrolment, RigUpperFace) and tracks the kept frames again with it
// (RetrackReference: the upper face's reference from the person's own expressions);
// BuildEnrolment() turns it into the training recording (strain with the tracked face as b and x)
// and the calibration sequence's recording, on the strain stream's clock, and checks that the
// person was seen and moved. Unlike `run`, this is not a per-frame publish path: it appends to
// growing buffers (as `run --record` does).
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "facecast/capture/face/example_rigging.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/capture/live/sources.h"
#include "facecast/capture/strain/enrolment.h"
#include "facecast/capture/strain/recording.h"
#include "facecast/capture/strain/strain_input.h"

namespace facecast::capture::live {

// ---- Personalisation from the outside camera ----------------------------------------------------

struct OutsidePersonalizeOptions {
  double camera_distance_m = kOutsideCameraDistanceM;  // Where the person sits (mouth to camera).
  double crop_radius_m = 0.2;  // Depth further than this from the guessed mouth is not the face.
  // Every this many pixels of the neutral's median depth are used. 1: from 45 cm a face has a
  // quarter of the pixels the headset's camera gives it, and every second one (Personalize's
  // habit) left a facecap head's neutral reading 0.33 through the headset (0.05 with all of them;
  // capture/live/README.md, "Rigging from the holds").
  int depth_stride = 1;
  face::PersonalizeOptions personalize;  // rim_margin_m is ignored: there is no headset in view.
};

struct OutsideFace {
  // The personalised face. Its camera_from_model is the head-mounted camera's nominal pose for this
  // face (NominalCameraFromModel), what `run` starts its pose lock from; the outside pose is below.
  face::PersonalFace face;
  Eigen::Isometry3f outside_camera_from_model = Eigen::Isometry3f::Identity();
  face::PersonalizeResult details;
  Eigen::Vector3f nose_tip_camera = Eigen::Vector3f::Zero();  // Where the depth put the nose tip.
  std::size_t depth_points = 0;
};

// Personalize() (capture/face) from neutral frames of the outside camera. Personalize starts from
// the head-mounted nominal pose, so the depth points are first moved into that camera's place: the
// person's position is guessed from the depth (the nearest surface near the image centre is the
// nose tip, at `camera_distance_m`'s depth or wherever it is), the points are cropped to the head
// and mapped by N * G^-1 (N the nominal head-mounted pose, G the guessed outside pose); the fitted
// pose is mapped back the same way. Errors: no frame, no depth near the image centre, no overlap.
Result<OutsideFace> PersonalizeFromOutside(const face::FaceModel& generic,
                                           const std::vector<face::RgbdFrame>& neutral,
                                           const face::CameraIntrinsics& intrinsics,
                                           const OutsidePersonalizeOptions& options);

// ---- The holds as rigging examples (example-based rigging, capture/face/example_rigging.h) ------

// The rigging prompt of a script expression: its targets on all 28 channels. The lower ones are the
// prompts RigFromExamples estimates the performed weights around; the upper ones (brows, cheek
// squint and puff, which the outside camera sees move) are held at the prompt
// (ExampleRiggingOptions::hold_upper_at_prompt), so their motion is not learnt into b0 and B.
face::ExamplePrompt EnrolmentRigPrompt(const strain::EnrolmentExpression& expression);

struct HoldExampleOptions {
  double settle_fraction = 0.5;  // Of each hold, left out at its start (the face getting there).
  int max_frames = 15;           // Consecutive frames per example at most (then their median).
  // The last this many consecutive frames of the countdown before each hold (the face relaxed,
  // a second or so before the expression: RestExampleWindow) make the example's rest
  // (RiggingExample::rest_depth, their median), which starts and steadies the hold's pose lock
  // (UseOutsideCameraRigging); 0: no rests.
  int rest_frames = 15;
  bool IsValid(std::string* why) const;
};
// The part of a step's hold whose frames make its example, on the strain clock: [first, second).
std::pair<double, double> HoldExampleWindow(const strain::EnrolmentStep& step,
                                            const HoldExampleOptions& options);
// The part of a step whose frames make its rest: its countdown, [countdown_start_s, hold_start_s)
// (the script has the person neutral there; the previous expression was released before it).
std::pair<double, double> RestExampleWindow(const strain::EnrolmentStep& step);

struct HoldExample {
  int step = 0;         // Index into the schedule.
  int first_frame = 0;  // Camera frame numbers (from 0: the recording's, `--record`), inclusive.
  int last_frame = 0;
  int rest_first = -1;  // The rest's frames (inclusive); -1: no rest (example.rest_depth empty).
  int rest_last = -1;
  // The expression's name, EnrolmentRigPrompt, the median depth, and its rest's median depth.
  face::RiggingExample example;
};

// Each hold's example from the camera's frames as they come: up to max_frames consecutive frames
// from the start of its window are copied, and their per-pixel median (face::MedianDepthImage) is
// taken as soon as the window is over. Frame numbers must be consecutive for one example's frames
// to be one range; a gap closes the example. The rest: the last rest_frames consecutive frames of
// the countdown before the hold (a gap starts them again), their median taken when the countdown
// is over. Bounded memory, and no allocation per camera frame: max_frames + rest_frames frame
// buffers, each reused once it has held a frame, and one rest's median.
class HoldExampleCollector {
 public:
  HoldExampleCollector(std::vector<strain::EnrolmentStep> schedule, HoldExampleOptions options);
  void Add(const cv::Mat& depth, double clock_s, int frame_number);
  // Closes the example in progress; the examples in schedule order (a hold without frames has
  // none).
  std::vector<HoldExample> Finish();

 private:
  void Close();
  void TakeRest(int step);
  std::vector<strain::EnrolmentStep> schedule_;
  HoldExampleOptions options_;
  std::vector<face::RgbdFrame> frames_;  // max_frames slots; the hold in progress's first held_.
  int held_ = 0;
  int step_ = -1, first_frame_ = 0, last_frame_ = 0;
  // rest_frames slots, a ring: the countdown in progress's last min(rest_count_, rest_frames).
  std::vector<face::RgbdFrame> rest_ring_;
  int rest_count_ = 0;
  int rest_step_ = -1, rest_last_ = -1;
  cv::Mat rest_depth_;  // The hold in progress's rest (its median), and its frames.
  int rest_depth_step_ = -1, rest_depth_first_ = -1, rest_depth_last_ = -1;
  std::vector<HoldExample> done_;
};

// DIR/prompts.csv for the recorded sequence (capture/face/README.md, "The examples folder"): one
// row per example, its frame range, the expression's name and its 28 target weights.
Status SaveHoldPrompts(const std::filesystem::path& path, const std::vector<HoldExample>& examples);

// The rigging's smoothness (ExampleRiggingOptions::smoothness) for the outside camera: its depth
// is coarser and noisier per vertex than the headset's (320x240 at 45 cm, 1 mm); at the default 3
// our own avatar (whose transferred expressions are already its own) tracked 0.087 -> 0.116 after
// rigging, at 30 0.087 -> 0.088, while a facecap head gains as much (0.121 -> 0.087) at both
// (capture/live/README.md, "Rigging from the holds").
inline constexpr double kOutsideRigSmoothness = 30.0;

// How enrol rigs (RigEnrolment, RigUpperFace; `personalize --outside-camera-cm --examples`): the
// smoothness above, the prompts' upper face held (hold_upper_at_prompt), and each hold's rest (the
// countdown before it, HoldExampleOptions::rest_frames) the start and prior of the hold's own
// pose (rest_prior_deg / rest_prior_mm): the person sits in front of the camera and may move
// between the rest and the hold, so the rest's pose cannot simply be held (as the headset's is).
inline constexpr double kOutsideRestPriorDeg = 1.0;
inline constexpr double kOutsideRestPriorMm = 1.0;
face::ExampleRiggingOptions OutsideRiggingOptions();

struct RiggedEnrolment {
  face::PersonalFace face;  // Rigged; camera_from_model the head-mounted nominal one, as before.
  face::ExampleRiggingResult details;
  std::size_t examples = 0;  // Including the personalisation's neutral.
};
// RigFromExamples (capture/face) on the personalised face from the holds the outside camera saw,
// with the personalisation's own neutral frames (their median, `neutral_depth`) as one more
// neutral example at the end, as `personalize --examples` adds its --sequence: every example's
// pose lock starts from the outside camera's pose (OutsideFace::outside_camera_from_model), and the
// prompts' upper face is held (`options.hold_upper_at_prompt` is forced on). `personalize
// --sequence DIR/rgbd --first-frame F --frames N --outside-camera-cm CM --examples DIR/rgbd` does
// the same offline from `enrol --record DIR`'s files.
Result<RiggedEnrolment> RigEnrolment(const OutsideFace& face,
                                     std::vector<face::RiggingExample> examples,
                                     const cv::Mat& neutral_depth,
                                     const face::CameraIntrinsics& intrinsics,
                                     face::ExampleRiggingOptions options);

// ---- The live capture ---------------------------------------------------------------------------

// The full-face tracker's options in front of the outside camera (EnrolmentSessionOptions::tracker,
// hence RetrackReference in enrol): the pose refined from each frame alone (pose_memory_frames 1)
// instead of the headset's 100 frames. A headset is fixed to the head and its pose is one constant
// worth averaging; a seated person's head moves in front of the camera, slowly (drift) and with
// each expression, and a 100-frame memory lagged it by millimetres: with the simulated head moving
// (SeatedHeadMotion) EnrolCli's reference was 0.255-0.258 upper RMSE / 0.116-0.117 lower MAE at
// 100 frames, 0.172 at 10, 0.153 at 5, 0.130-0.132 at 3, 0.084-0.102 at 1 (against 0.056 with the
// head still); with the head still, 1 frame reads 0.058 / 0.029 (100: 0.056 / 0.026).
// capture/live/README.md, "The simulated head moves in enrol too".
inline constexpr int kOutsidePoseMemoryFrames = 1;
face::TrackerOptions OutsideTrackerOptions();

struct EnrolmentSessionOptions {
  // The neutral pose's window on the strain clock (s since the first strain sample): its camera
  // frames personalise the face. Frames before the window are kept for tracking too.
  double neutral_start_s = 0;
  double neutral_end_s = 0;
  int neutral_frames = 10;  // Taken from the window (at least 3 are needed).
  OutsidePersonalizeOptions outside;
  face::TrackerOptions tracker = OutsideTrackerOptions();  // full_face is forced on.
  std::size_t max_buffered_frames = 900;  // Frames held while personalising (30 s at 30 fps).
  // Once personalised, the frames buffered meanwhile are tracked this many (at least 2) per new
  // camera frame, the camera being read between them; what is left when the session stops is
  // tracked then.
  int catch_up_frames = 4;
  std::filesystem::path record_dir;  // Non-empty: the camera frames as DIR/rgbd/.
  // Every tracked frame's depth, cropped to the face's box, is kept for re-tracking the upper
  // face's reference after the rigging (RetrackReference), up to this many MB (0: none). At 320x240
  // from 45 cm the box is 113x168 pixels on our avatar 7, 95x204 on a facecap head (38-39 KB a
  // frame): the default script (170 s) at 30 fps is about 200 MB; frames past the cap are counted
  // (EnrolmentCapture::reference_frames_dropped).
  std::size_t max_reference_mb = 384;
  // The script's steps: each hold's frames become a rigging example (HoldExampleCollector); empty =
  // none are kept.
  std::vector<strain::EnrolmentStep> example_schedule;
  HoldExampleOptions examples;
  std::FILE* log = stderr;
};

struct EnrolmentInputs {
  std::unique_ptr<strain::StrainInput> strain;
  std::unique_ptr<face::RgbdSource> rgbd;
  std::unique_ptr<PoseSource> pose;  // May be null.
  face::FaceModel generic;           // The face model personalised (identity basis needed).
};

struct StrainRecord {
  double device_s = 0;          // The board's clock.
  std::int64_t arrival_ns = 0;  // Steady clock.
  strain::GaugeVector volts = strain::GaugeVector::Zero();
};
struct TrackedRecord {
  double clock_s = 0;  // Strain clock (s since the first strain sample) when the frame came in.
  std::array<float, kChannelCount> weights{};
  double confidence = 0;
  std::uint8_t flags = 0;
};
// One tracked frame's depth kept for the re-tracking: the face's box of it (the rest is not the
// face: RetrackReference puts the crop back into an empty image of the camera's size).
struct ReferenceFrame {
  double clock_s = 0;  // As TrackedRecord::clock_s.
  double time_s = 0;   // The source's time stamp (RgbdFrame::time_s).
  cv::Rect box;        // Where `depth` sits in the camera's image.
  cv::Mat depth;       // CV_16UC1, box.size().
};
struct PoseRecord {
  double clock_s = 0;
  HeadPose pose;
  bool tracked = true;
};

struct EnrolmentCapture {
  std::vector<StrainRecord> strain;
  std::vector<TrackedRecord> frames;
  std::vector<PoseRecord> poses;
  std::optional<OutsideFace> face;  // Empty when personalisation failed (problem says why).
  face::LockSummary lock;
  strain::ReceiverStats strain_stats;
  std::uint64_t camera_frames = 0;   // Frames the source delivered after the first strain sample.
  std::uint64_t camera_errors = 0;   // Frames the source failed to deliver.
  std::uint64_t dropped_frames = 0;  // Not tracked: the buffer was full while personalising.
  bool camera_ended = false;
  std::string problem;       // The first thing that went wrong on the camera side ("" = none).
  double personalize_s = 0;  // Wall time of the personalisation.
  double tracking_ms = 0;    // Mean per tracked frame.
  // The holds' rigging examples (EnrolmentSessionOptions::example_schedule), and the
  // personalisation's neutral frames: their median depth, their frame numbers (first, count).
  std::vector<HoldExample> examples;
  cv::Mat neutral_depth;
  int neutral_first_frame = -1;
  int neutral_frame_count = 0;
  // The tracked frames' depth in the face's box (EnrolmentSessionOptions::max_reference_mb), in
  // the order tracked (= capture order), and those not kept for the cap.
  std::vector<ReferenceFrame> reference_frames;
  std::uint64_t reference_frames_dropped = 0;
  cv::Rect face_box;  // The personalised face's projection in the outside camera, with a margin.
};

// What the rigging needs of an enrolment (RigEnrolment, RigUpperFace), as soon as the script's
// last hold is over and the face is personalised: `enrol` rigs during the calibration sequence
// instead of after it. The same examples, neutral depth and face Finish() hands over then.
struct EnrolmentExamples {
  OutsideFace face;
  std::vector<HoldExample> examples;
  cv::Mat neutral_depth;
};

class EnrolmentSession {
 public:
  static Result<std::unique_ptr<EnrolmentSession>> Start(EnrolmentInputs inputs,
                                                         const EnrolmentSessionOptions& options);
  ~EnrolmentSession();
  EnrolmentSession(const EnrolmentSession&) = delete;
  EnrolmentSession& operator=(const EnrolmentSession&) = delete;

  // Seconds since the first strain sample, now (-1 before it); thread-safe.
  double Clock() const;
  // Seconds since the last strain sample arrived (-1 before the first); thread-safe.
  double StrainSilence() const;
  std::uint64_t strain_samples() const;
  std::uint64_t tracked_frames() const;
  bool personalised() const;
  std::string camera_problem() const;
  // The holds' examples once complete (EnrolmentSessionOptions::example_schedule's last step over,
  // a camera frame after it) and the face personalised; empty before, or without a schedule.
  // Thread-safe.
  std::optional<EnrolmentExamples> CompleteExamples() const;
  // Stops every thread and hands over the capture (call once): first it waits for a personalisation
  // still running and tracks the frames buffered meanwhile.
  EnrolmentCapture Finish();

 private:
  struct Impl;
  explicit EnrolmentSession(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// ---- The upper face's reference from the person's own expressions -----------------------------
//
// RigFromExamples refines b0 and the lower channels only; the upper ones are held at the prompt
// (hold_upper_at_prompt), so their expressions stay the generic ones transferred, which on a real
// head do not follow its own (browInnerUp read 0.00 where the head performs 1: capture/live/
// README.md, "The upper face's reference"). RigUpperFace is a second pass of the same rigging with
// the upper channels refined: RigFromExamples rigs the 8 upper channels and the lower ones but the
// first 8 (ExampleRiggingOptions::rigged_channels: at most 20 weights per example), which are held
// at the weights the first pass estimated for them, so it estimates the upper weights around the
// prompt and corrects their expressions from the holds (the holds' rests start and steady their
// poses, but are not rigged as neutral examples again: measured better without). The first pass's
// face (`rigged`) is the start; `details` gets the second pass's figures. (It swapped the model's
// upper and lower slots before rigged_channels existed: the same result, bit for bit.)
Result<face::FaceModel> RigUpperFace(const OutsideFace& face, const RiggedEnrolment& rigged,
                                     std::vector<face::RiggingExample> examples,
                                     const cv::Mat& neutral_depth,
                                     const face::CameraIntrinsics& intrinsics,
                                     face::ExampleRiggingOptions options,
                                     face::ExampleRiggingResult* details);

// The full-face tracker (all 28 channels) over the kept frames with `model`, from the outside
// camera's pose (locked on `neutral_depth`, or on the first frame when it is empty): the reference
// BuildEnrolment interpolates, in place of the live tracking's. `progress` (may be null) gets a
// line every 500 frames. Errors: no frame, the lock finding no face.
Result<std::vector<TrackedRecord>> RetrackReference(
    const std::vector<ReferenceFrame>& frames, const face::FaceModel& model,
    const face::CameraIntrinsics& intrinsics, const Eigen::Isometry3f& outside_camera_from_model,
    const cv::Mat& neutral_depth, face::TrackerOptions options, std::FILE* progress);

// ---- From the capture to the training data ------------------------------------------------------

struct EnrolmentData {
  strain::Recording training;  // The script: t (from 0), s0..s7, b.* and x.* (the tracked face).
  strain::Recording sequence;  // The calibration sequence: t, s0..s7 (what the GMM models).
  // Per expression of the script: the tracked face over its hold, less the neutral hold's.
  std::array<double, strain::kEnrolmentExpressionCount> movement{};
  double covered = 0;  // Fraction of the script's strain samples that had a tracked frame near.
};

struct EnrolmentDataOptions {
  double max_gap_s = 0.2;     // A strain sample needs tracked frames within this on both sides.
  double min_coverage = 0.8;  // Of the script's samples.
  double min_movement = 0.1;  // Largest channel change of an expression, to count as moved.
  int min_moved_expressions = 10;  // Of the 19 expressions after neutral.
};

// The training recording: every strain sample of the script ([0, script_end_s)) with the tracked
// face linearly interpolated at its time (x.* all 28 channels, b.* the lower ones); the sequence:
// every strain sample of [script_end_s, sequence_end_s). Errors say what to do: too few strain
// samples, the camera's frames not covering the script, a person who does not move.
Result<EnrolmentData> BuildEnrolment(const EnrolmentCapture& capture,
                                     std::span<const strain::EnrolmentStep> schedule,
                                     double sequence_end_s, const EnrolmentDataOptions& options);

}  // namespace facecast::capture::live
