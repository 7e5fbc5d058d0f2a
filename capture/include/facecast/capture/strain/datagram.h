// The acquisition unit's UDP datagram: one sample of the eight bridges (byte layout and test
// vectors in capture/strain/README.md). Little-endian, 52 bytes:
//   0  4  magic "FCSG"
//   4  1  version (1)
//   5  1  gauge count (8)
//   6  2  flags (0; reserved)
//   8  4  sequence number, +1 per sample, wrapping
//  12  8  device timestamp, microseconds since the unit started
//  20 32  eight int32 ADC codes (24-bit range, sign-extended); volts = code · BridgeConfig::lsb_v()
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "facecast/capture/strain/bridge.h"
#include "facecast/capture/strain/types.h"

namespace facecast::capture::strain {

inline constexpr std::size_t kDatagramSize = 52;
inline constexpr std::uint8_t kDatagramVersion = 1;

struct StrainDatagram {
  std::uint32_t sequence = 0;
  std::uint64_t device_time_us = 0;
  std::array<std::int32_t, kGaugeCount> codes{};
};

enum class DatagramError {
  kOk,
  kWrongSize,  // Not exactly kDatagramSize bytes.
  kBadMagic,
  kBadVersion,
  kBadGaugeCount,
  kBadFlags,
  kCodeOutOfRange,  // A code outside the 24-bit range.
};
const char* DatagramErrorName(DatagramError error);

// Writes exactly kDatagramSize bytes. Allocation-free.
void EncodeDatagram(const StrainDatagram& datagram, std::span<std::uint8_t, kDatagramSize> out);
// Never trusts the bytes: any malformation is an error code, never a crash. Allocation-free.
DatagramError DecodeDatagram(std::span<const std::uint8_t> bytes, StrainDatagram* out);

// ADC codes <-> bridge volts (round to nearest, clamped to the 24-bit range).
std::int32_t VoltsToCode(double volts, const BridgeConfig& bridge);
double CodeToVolts(std::int32_t code, const BridgeConfig& bridge);

}  // namespace facecast::capture::strain
