#include "facecast/capture/strain/datagram.h"

#include <cmath>

namespace facecast::capture::strain {
namespace {

constexpr std::uint8_t kMagic[4] = {'F', 'C', 'S', 'G'};
constexpr std::int32_t kCodeMax = (1 << 23) - 1;
constexpr std::int32_t kCodeMin = -(1 << 23);

void Put(std::uint64_t value, int bytes, std::uint8_t* out) {
  for (int i = 0; i < bytes; ++i) out[i] = static_cast<std::uint8_t>(value >> (8 * i));
}
std::uint64_t Get(const std::uint8_t* in, int bytes) {
  std::uint64_t value = 0;
  for (int i = 0; i < bytes; ++i) value |= static_cast<std::uint64_t>(in[i]) << (8 * i);
  return value;
}

}  // namespace

const char* DatagramErrorName(DatagramError error) {
  switch (error) {
    case DatagramError::kOk:
      return "ok";
    case DatagramError::kWrongSize:
      return "wrong size";
    case DatagramError::kBadMagic:
      return "bad magic";
    case DatagramError::kBadVersion:
      return "unsupported version";
    case DatagramError::kBadGaugeCount:
      return "wrong gauge count";
    case DatagramError::kBadFlags:
      return "reserved flags set";
    case DatagramError::kCodeOutOfRange:
      return "ADC code out of the 24-bit range";
  }
  return "unknown";
}

void EncodeDatagram(const StrainDatagram& d, std::span<std::uint8_t, kDatagramSize> out) {
  std::uint8_t* p = out.data();
  for (int i = 0; i < 4; ++i) p[i] = kMagic[i];
  p[4] = kDatagramVersion;
  p[5] = kGaugeCount;
  Put(0, 2, p + 6);
  Put(d.sequence, 4, p + 8);
  Put(d.device_time_us, 8, p + 12);
  for (int g = 0; g < kGaugeCount; ++g) {
    Put(static_cast<std::uint32_t>(d.codes[g]), 4, p + 20 + 4 * g);
  }
}

DatagramError DecodeDatagram(std::span<const std::uint8_t> bytes, StrainDatagram* out) {
  if (bytes.size() != kDatagramSize) return DatagramError::kWrongSize;
  const std::uint8_t* p = bytes.data();
  for (int i = 0; i < 4; ++i) {
    if (p[i] != kMagic[i]) return DatagramError::kBadMagic;
  }
  if (p[4] != kDatagramVersion) return DatagramError::kBadVersion;
  if (p[5] != kGaugeCount) return DatagramError::kBadGaugeCount;
  if (Get(p + 6, 2) != 0) return DatagramError::kBadFlags;
  StrainDatagram d;
  d.sequence = static_cast<std::uint32_t>(Get(p + 8, 4));
  d.device_time_us = Get(p + 12, 8);
  for (int g = 0; g < kGaugeCount; ++g) {
    const auto code = static_cast<std::int32_t>(static_cast<std::uint32_t>(Get(p + 20 + 4 * g, 4)));
    if (code < kCodeMin || code > kCodeMax) return DatagramError::kCodeOutOfRange;
    d.codes[g] = code;
  }
  *out = d;
  return DatagramError::kOk;
}

std::int32_t VoltsToCode(double volts, const BridgeConfig& bridge) {
  const double code = std::round(volts / bridge.lsb_v());
  if (!(code > kCodeMin)) return kCodeMin;
  if (!(code < kCodeMax)) return kCodeMax;
  return static_cast<std::int32_t>(code);
}

double CodeToVolts(std::int32_t code, const BridgeConfig& bridge) {
  return static_cast<double>(code) * bridge.lsb_v();
}

}  // namespace facecast::capture::strain
