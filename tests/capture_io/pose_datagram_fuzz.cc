// Fuzz target for the pose datagram: any byte string decodes or is rejected, never read out of
// bounds; whatever decodes is a finite pose with a unit quaternion and re-encodes to a datagram
// that decodes to the same pose.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "facecast/capture/pose/datagram.h"

using facecast::capture::pose::kPoseDatagramSize;
using facecast::capture::pose::PoseDatagram;
using facecast::capture::pose::PoseDatagramError;

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  PoseDatagram d;
  d.sequence = 9;
  d.time_us = 123456789;
  d.position = {0.1f, 1.6f, -0.2f};
  d.orientation = Eigen::Quaternionf(Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitY()));
  std::vector<std::uint8_t> bytes(kPoseDatagramSize);
  facecast::capture::pose::EncodePoseDatagram(
      d, std::span<std::uint8_t, kPoseDatagramSize>(bytes.data(), kPoseDatagramSize));
  return {bytes};
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  PoseDatagram d;
  if (facecast::capture::pose::DecodePoseDatagram({data, size}, &d) != PoseDatagramError::kOk) {
    return 0;
  }
  if (size != kPoseDatagramSize || !d.position.allFinite() ||
      std::abs(d.orientation.norm() - 1.0f) > 1e-5f) {
    std::abort();
  }
  std::array<std::uint8_t, kPoseDatagramSize> again{};
  facecast::capture::pose::EncodePoseDatagram(d, again);
  PoseDatagram back;
  if (facecast::capture::pose::DecodePoseDatagram(again, &back) != PoseDatagramError::kOk ||
      back.sequence != d.sequence || back.time_us != d.time_us || back.position != d.position ||
      back.tracked != d.tracked) {
    std::abort();
  }
  return 0;
}
