// The serial strain board's line protocol (capture/strain/README.md, "Serial strain board"): ASCII
// lines a microcontroller with an HX711- or ADS1256-class 24-bit ADC can print.
//
//   $FCH,1,8,<lsb_nV>,<rate_Hz>*<CRC>\r\n                      header: the board's ADC scale
//   $FCS,<sequence>,<device_us>,<c0>,...,<c7>*<CRC>\r\n        one sample of the eight bridges
//
// CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor) of the bytes
// between '$' and '*', as four hex digits. volts = code · lsb_nV · 1e-9.
//
// Everything here is pure, allocation-free and thread-safe.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "facecast/capture/strain/types.h"

namespace facecast::capture::strain {

inline constexpr int kSerialProtocolVersion = 1;
// Longest accepted line, '$' to '\n' inclusive. A sample line is at most 115 bytes.
inline constexpr std::size_t kMaxSerialLine = 160;
// ADC codes are 24-bit two's complement values, sign-extended.
inline constexpr std::int32_t kMinSerialCode = -(1 << 23);
inline constexpr std::int32_t kMaxSerialCode = (1 << 23) - 1;

enum class SerialLineKind { kHeader, kSample };

struct SerialLine {
  SerialLineKind kind = SerialLineKind::kSample;
  // kHeader:
  double lsb_nv = 0.0;  // Volts per code, in nanovolts.
  int rate_hz = 0;      // The board's sample rate (informative).
  // kSample:
  std::uint32_t sequence = 0;
  std::uint64_t device_time_us = 0;
  std::array<std::int32_t, kGaugeCount> codes{};
};

enum class SerialLineError {
  kOk,
  kNoStart,           // Does not begin with '$'.
  kNoChecksum,        // No '*' followed by four hex digits at the end.
  kChecksumMismatch,  // The four hex digits are not the CRC of the line.
  kUnknownType,       // Neither "FCS" nor "FCH".
  kFieldCount,        // Too few or too many comma-separated fields.
  kBadNumber,         // A field is not a number of the expected kind.
  kOutOfRange,     // A code outside 24 bits, an lsb not in [1e-6, 1e6] nV, a rate not in 1..100000.
  kBadVersion,     // Header version is not kSerialProtocolVersion.
  kBadGaugeCount,  // Header gauge count is not 8.
};
const char* SerialLineErrorName(SerialLineError error);

// Details of a failed parse, for the log line.
struct SerialLineDiagnosis {
  int field = -1;              // 0-based field after the type (kBadNumber, kOutOfRange), or -1.
  std::uint16_t stated = 0;    // kChecksumMismatch: the CRC the line carries...
  std::uint16_t computed = 0;  // ... and the CRC of its bytes.
};

std::uint16_t SerialCrc16(std::span<const char> bytes);

// `line` is one line without its terminator ('\r' and '\n' already stripped). Never trusts it.
SerialLineError ParseSerialLine(std::string_view line, SerialLine* out,
                                SerialLineDiagnosis* diagnosis = nullptr);

// Formats a line with its CRC and "\r\n" into `out`; returns its length (0 if `out` is too small,
// kMaxSerialLine always suffices). Codes are written as given (the caller keeps them in 24 bits).
std::size_t FormatSerialSample(std::uint32_t sequence, std::uint64_t device_time_us,
                               const std::array<std::int32_t, kGaugeCount>& codes,
                               std::span<char> out);
std::size_t FormatSerialHeader(double lsb_nv, int rate_hz, std::span<char> out);

}  // namespace facecast::capture::strain
