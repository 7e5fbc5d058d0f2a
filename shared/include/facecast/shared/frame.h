// One captured face frame: what a participant publishes and every other member receives.
#pragma once

#include <array>
#include <cstdint>

#include "facecast/shared/channels.h"

namespace facecast {

// Head position in metres and orientation as a unit quaternion, in the participant's tracking space
// (right-handed, +y up, -z forward, as glTF).
struct HeadPose {
  std::array<float, 3> position_m{0.0f, 0.0f, 0.0f};
  std::array<float, 4> rotation_wxyz{1.0f, 0.0f, 0.0f, 0.0f};
};

// Per-frame state bits. Receivers treat a channel group whose "lost" bit is set as unknown (hold or
// fade to neutral), not as zero.
enum FrameFlag : std::uint8_t {
  kUpperFaceNoContact = 1u << 0,  // Strain gauges not in contact with the face.
  kLowerFaceLost = 1u << 1,       // RGB-D mouth tracking lost.
  kHeadPoseLost = 1u << 2,        // Head pose not tracked; keep the last one.
  kCalibrating = 1u << 3,         // The per-wearing calibration is running.
  kSimulated = 1u << 4,           // Produced by a simulator, not by hardware.
  kLipsNotFound = 1u << 5,        // Lip features not found: lower face from depth alone.
};

struct Frame {
  std::uint32_t participant_id = 0;
  std::uint32_t sequence = 0;  // Per participant, +1 per published frame, wraps at 2^32.
  // Capture time in microseconds on the holder's monotonic clock: the client library moves it to
  // the server's clock for the wire and back to the receiver's on arrival (PROTOCOL.md).
  std::uint64_t capture_time_us = 0;
  std::array<float, kChannelCount> weights{};  // In [0, 1], in kChannels order.
  HeadPose head;
  float confidence = 1.0f;  // In [0, 1]: how much the sender trusts this frame.
  std::uint8_t flags = 0;   // FrameFlag bits.
};

}  // namespace facecast
