#include "facecast/capture/pose/datagram.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include "facecast/shared/little_endian.h"

namespace facecast::capture::pose {
namespace {

constexpr std::uint8_t kMagic[4] = {'F', 'C', 'P', 'S'};

template <typename T>
void Put(std::uint8_t* at, T value) {
  StoreLittleEndian(value, at);
}
template <typename T>
T Get(const std::uint8_t* at) {
  return LoadLittleEndian<T>(at);
}

}  // namespace

const char* PoseDatagramErrorName(PoseDatagramError error) {
  switch (error) {
    case PoseDatagramError::kOk:
      return "ok";
    case PoseDatagramError::kWrongSize:
      return "wrong size (a pose datagram is 48 bytes)";
    case PoseDatagramError::kBadMagic:
      return "bad magic (not \"FCPS\")";
    case PoseDatagramError::kBadVersion:
      return "unsupported version (expected 1)";
    case PoseDatagramError::kBadFlags:
      return "reserved flag bits or reserved field not 0";
    case PoseDatagramError::kNotFinite:
      return "a NaN or infinity in the pose";
    case PoseDatagramError::kBadPosition:
      return "position farther than 1000 m from the origin";
    case PoseDatagramError::kBadQuaternion:
      return "orientation is not a unit quaternion (norm outside [0.99, 1.01])";
  }
  return "unknown error";
}

void EncodePoseDatagram(const PoseDatagram& d, std::span<std::uint8_t, kPoseDatagramSize> out) {
  std::uint8_t* p = out.data();
  std::memcpy(p, kMagic, 4);
  p[4] = kPoseDatagramVersion;
  p[5] = d.tracked ? kPoseFlagTracked : 0;
  Put<std::uint16_t>(p + 6, 0);
  Put<std::uint32_t>(p + 8, d.sequence);
  Put<std::uint64_t>(p + 12, d.time_us);
  for (std::size_t i = 0; i < 3; ++i) {
    Put<float>(p + 20 + 4 * i, d.position(static_cast<Eigen::Index>(i)));
  }
  Put<float>(p + 32, d.orientation.x());
  Put<float>(p + 36, d.orientation.y());
  Put<float>(p + 40, d.orientation.z());
  Put<float>(p + 44, d.orientation.w());
}

PoseDatagramError DecodePoseDatagram(std::span<const std::uint8_t> bytes, PoseDatagram* out) {
  if (bytes.size() != kPoseDatagramSize) return PoseDatagramError::kWrongSize;
  const std::uint8_t* p = bytes.data();
  if (std::memcmp(p, kMagic, 4) != 0) return PoseDatagramError::kBadMagic;
  if (p[4] != kPoseDatagramVersion) return PoseDatagramError::kBadVersion;
  if ((p[5] & ~kPoseFlagTracked) != 0 || Get<std::uint16_t>(p + 6) != 0) {
    return PoseDatagramError::kBadFlags;
  }
  PoseDatagram d;
  d.tracked = (p[5] & kPoseFlagTracked) != 0;
  d.sequence = Get<std::uint32_t>(p + 8);
  d.time_us = Get<std::uint64_t>(p + 12);
  float q[4];
  for (std::size_t i = 0; i < 3; ++i) {
    d.position(static_cast<Eigen::Index>(i)) = Get<float>(p + 20 + 4 * i);
  }
  for (std::size_t i = 0; i < 4; ++i) q[i] = Get<float>(p + 32 + 4 * i);
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(d.position(i))) return PoseDatagramError::kNotFinite;
  }
  for (float v : q) {
    if (!std::isfinite(v)) return PoseDatagramError::kNotFinite;
  }
  if (!(d.position.norm() <= kMaxPositionM)) return PoseDatagramError::kBadPosition;
  const double norm = std::sqrt(double{q[0]} * q[0] + double{q[1]} * q[1] + double{q[2]} * q[2] +
                                double{q[3]} * q[3]);
  if (!(norm >= 0.99 && norm <= 1.01)) return PoseDatagramError::kBadQuaternion;
  d.orientation = Eigen::Quaternionf(q[3], q[0], q[1], q[2]);  // (w, x, y, z)
  d.orientation.normalize();
  *out = d;
  return PoseDatagramError::kOk;
}

}  // namespace facecast::capture::pose
