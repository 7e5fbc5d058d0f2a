// The live camera and head pose sources of `facecast-capture run` (the strain side is
// strain::StrainInput, strain/strain_input.h: udp:// or serial:):
//   RgbdSource    sequence:DIR (a recorded folder played at its timestamps),
//   synthetic[:SEED|:HEAD.glb][@HOST:PORT]
//                 (the synthetic camera, live, on avatar SEED or any ARKit-named glTF head;
//                 scene.h) or openni2[:URI] (face/openni2_source.h)
//   PoseSource    udp://HOST:PORT (the head pose datagram, capture/pose)
// Each source is owned by one thread of the loop; Receive/Next block for at most their timeout.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/frame.h"
#include "facecast/shared/status.h"

namespace facecast::capture::live {

// ---- RGB-D --------------------------------------------------------------------------------------

struct RgbdSpec {
  enum class Kind { kOpenNi2, kSequence, kSynthetic } kind = Kind::kSynthetic;
  std::string uri;         // openni2: device URI or .oni file ("" = any device)
  std::string dir;         // sequence
  std::uint64_t seed = 1;  // synthetic: the person (avatar SEED) and the camera's noise
  // synthetic:HEAD.glb: a glTF head with ARKit-named morph targets is the person instead of avatar
  // SEED (its own targets driven by the weights, its texture; the camera's noise from `seed`, 1).
  std::filesystem::path head;
  std::string scene_host;  // synthetic@HOST:PORT: the scene comes from `simulate --live`
  std::uint16_t scene_port = 0;
};

// "openni2[:URI]", "sequence:DIR", "synthetic[:SEED|:HEAD.glb][@HOST:PORT]" (HEAD ends in .glb or
// .gltf; anything else after "synthetic:" must be a SEED).
Result<RgbdSpec> ParseRgbdSpec(const std::string& text);
// Who the synthetic camera shows, for messages: "avatar 7" or the head's path.
std::string SyntheticPerson(const RgbdSpec& spec);

// A live RGB-D source: face::RgbdSource whose Next() blocks until the next frame is due (a live
// camera's rate, a recording's timestamps) and stamps RgbdFrame::time_s in seconds on the steady
// clock (std::chrono::steady_clock, the loop's clock) at the frame's exposure, as a camera does:
// OpenNI2's device timestamps mapped onto the steady clock (DeviceClock), a recording's frame when
// it falls due, the synthetic camera the moment the scene it renders was so (the scene datagram's
// arrival, or its own performance's frame time), never when its rendering or the caller's reading
// finished. The loops (EnrolmentSession, LiveSession) time each frame by this stamp.

// A device's clock (a camera's frame timestamps, seconds since it started) on the steady clock. A
// frame is read after it was taken, so read time less device time is the clock offset plus that
// frame's delivery delay; the smallest seen is the offset plus the shortest delivery (for a USB
// camera read promptly, well under a millisecond). That estimate may rise by 100 ppm of the time
// since it was seen (a device crystal slower than ours), and starts again when the device time
// goes back (a recording played again from its start) or a frame would map a second before its
// read.
class DeviceClock {
 public:
  // The steady-clock time of a frame stamped `device_s` by the device and read at `read_s`.
  double Map(double device_s, double read_s);

 private:
  bool have_ = false;
  double offset_s_ = 0;  // Smallest read - device time seen...
  double seen_s_ = 0;    // ...at this read time.
  double last_device_s_ = 0;
};

struct RgbdOpenOptions {
  double synthetic_fps = 30;   // synthetic without a scene stream
  bool loop_sequence = false;  // sequence: start again at the end
  // synthetic: the enrolment placement (OutsideCameraOptions) instead of the head-mounted one.
  // There the person's head moves in front of the camera as a seated person's does
  // (SeatedHeadMotion, seeded as the camera is, at the performance's time: the scene datagram's
  // or the camera's own performance's), unless `still_head`. The head-mounted camera rides on the
  // head: the head's motion never moves the face in its image, so it has none.
  bool outside = false;
  bool still_head = false;  // outside: the head held still (enrol --still-head).
};

// The synthetic camera as `enrol` uses it: outside the headset, on a stand in front of the face,
// seeing all of it. An Astra/Carmine-class camera in its 320x240 mode (58 degrees across: fx = fy
// = 285; 640x480 tracked the upper face no better in enrol_full_face_test, 0.031 against 0.034
// mean error, at four times the rendering cost) 45 cm from the mouth on the head's forward axis,
// with 1 mm of depth noise there (the head-mounted model's 0.6 mm at 15 cm grows with z^2 and
// would give 5.4 mm, far above a structured-light camera at that range), no headset body, and
// the person sitting up to 5 mm and 3 degrees off the nominal place (drawn from `seed`).
inline constexpr double kOutsideCameraDistanceM = 0.45;
face::SyntheticCameraOptions OutsideCameraOptions(std::uint64_t seed);
// A person sitting in front of the outside camera does not hold the head still (only the
// head-mounted camera moves with it): how the simulated person's head moves there, for the
// simulated enrolment. Two parts, both in the head frame (face/head_frame.h) and rotating about
// a pivot 9 cm behind the mouth (about where the head turns on the neck):
//  - a slow postural drift: per axis two sinusoids of random period (8-40 s) and phase, up to
//    drift_mm / drift_deg per axis (so between a rest and the hold after it, a second or two
//    later, the head has drifted up to about a millimetre);
//  - the head moving with the face: per channel a random rigid twist of up to gesture_mm /
//    gesture_deg per axis at full weight, weighted by the channel's weight (people lift the head
//    with the brows, pull it back in disgust): a hold's pose differs from its rest's by about
//    1-2 mm and 1-2 degrees, in a direction of its own.
// These are assumed figures (of the size a seated person's head sways and moves with
// expressions), not measured on people. Deterministic for a seed; thread-safe (const).
struct SeatedHeadMotionOptions {
  double drift_mm = 2.0;
  double drift_deg = 1.5;
  double gesture_mm = 0.8;
  double gesture_deg = 0.8;
};
class SeatedHeadMotion {
 public:
  SeatedHeadMotion(const face::HeadFrame& head, std::uint64_t seed,
                   const SeatedHeadMotionOptions& options = {});
  // The head's displacement (model frame, SyntheticCamera::Render's head_motion) at `time_s`
  // while the face makes `weights`.
  Eigen::Isometry3f At(double time_s, const std::array<float, kChannelCount>& weights) const;

 private:
  Eigen::Isometry3f model_from_head_;
  std::array<std::array<double, 6>, 2> period_s_{}, phase_{};   // Per axis: rx ry rz tx ty tz.
  std::array<std::array<double, 6>, kChannelCount> gesture_{};  // Radians / metres.
  SeatedHeadMotionOptions options_;
};

// The synthetic camera on a glTF head, head-mounted: as `render --avatar HEAD.glb` places it, with
// the headset body's occlusion above its rim and the headset seated up to 3 mm / 3 degrees off
// its nominal place (drawn from `seed`). (On avatar SEED the head-mounted camera stays as it has
// always been live: the whole face, at the nominal pose.)
face::SyntheticCameraOptions HeadMountedHeadOptions(std::uint64_t seed);
Result<std::unique_ptr<face::RgbdSource>> OpenRgbdSource(const RgbdSpec& spec,
                                                         const RgbdOpenOptions& options = {});

// ---- Head pose ----------------------------------------------------------------------------------

struct PoseSample {
  std::uint64_t time_us = 0;  // Sender's timestamp.
  std::chrono::steady_clock::time_point arrival;
  HeadPose pose;
  bool tracked = true;  // False: the tracker says it lost the head (the pose is meaningless).
};

class PoseSource {
 public:
  virtual ~PoseSource() = default;
  virtual bool Receive(std::chrono::milliseconds timeout, PoseSample* out) = 0;
  virtual std::string Describe() const = 0;
};
// The sending end, for the simulated headset.
class PoseSink {
 public:
  virtual ~PoseSink() = default;
  virtual Status Send(std::uint64_t time_us, const HeadPose& pose) = 0;
};

// `endpoint` is "udp://HOST:PORT": pose::PoseReceiver / pose::PoseSender (capture/pose/README.md).
Result<std::unique_ptr<PoseSource>> OpenPoseSource(const std::string& endpoint);
Result<std::unique_ptr<PoseSink>> OpenPoseSink(const std::string& endpoint);

}  // namespace facecast::capture::live
