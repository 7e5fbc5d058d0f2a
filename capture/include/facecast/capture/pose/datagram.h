// The head-pose datagram an OpenXR (or other tracker) application sends to the capture process
// (byte layout and test vector in capture/pose/README.md). Little-endian, 48 bytes:
//   0  4  magic "FCPS"
//   4  1  version (1)
//   5  1  flags: bit 0 = tracked (0: the tracker lost the head; the pose is its last estimate)
//   6  2  reserved, 0
//   8  4  sequence number, +1 per datagram, wrapping
//  12  8  sender's timestamp, microseconds (e.g. XrTime / 1000)
//  20 12  position x, y, z: float32 metres (OpenXR: right-handed, +y up, −z forward)
//  32 16  orientation quaternion x, y, z, w: float32 (OpenXR's XrQuaternionf order), unit length
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <span>

namespace facecast::capture::pose {

inline constexpr std::size_t kPoseDatagramSize = 48;
inline constexpr std::uint8_t kPoseDatagramVersion = 1;
inline constexpr std::uint8_t kPoseFlagTracked = 0x01;
// Positions farther than this from the tracking origin are not a head.
inline constexpr float kMaxPositionM = 1000.0f;

struct PoseDatagram {
  std::uint32_t sequence = 0;
  std::uint64_t time_us = 0;
  bool tracked = true;
  Eigen::Vector3f position = Eigen::Vector3f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
};

enum class PoseDatagramError {
  kOk,
  kWrongSize,  // Not exactly kPoseDatagramSize bytes.
  kBadMagic,
  kBadVersion,
  kBadFlags,       // A reserved flag bit or the reserved field is not 0.
  kNotFinite,      // A NaN or infinity in the position or orientation.
  kBadPosition,    // Farther than kMaxPositionM.
  kBadQuaternion,  // Norm outside [0.99, 1.01]: not a rotation.
};
const char* PoseDatagramErrorName(PoseDatagramError error);

// Writes exactly kPoseDatagramSize bytes. Allocation-free.
void EncodePoseDatagram(const PoseDatagram& datagram,
                        std::span<std::uint8_t, kPoseDatagramSize> out);
// Never trusts the bytes. On success the orientation is renormalised to unit length.
// Allocation-free.
PoseDatagramError DecodePoseDatagram(std::span<const std::uint8_t> bytes, PoseDatagram* out);

}  // namespace facecast::capture::pose
