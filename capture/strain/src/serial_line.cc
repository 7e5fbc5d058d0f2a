#include "facecast/capture/strain/serial_line.h"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace facecast::capture::strain {
namespace {

int HexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

// Splits `body` at commas into at most `max` fields; returns how many there were (max + 1 when
// there are more).
int SplitFields(std::string_view body, std::string_view* fields, int max) {
  int count = 0;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = body.find(',', start);
    const std::string_view field = body.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    if (count == max) return max + 1;
    fields[count++] = field;
    if (comma == std::string_view::npos) return count;
    start = comma + 1;
  }
}

template <typename T>
bool ParseInteger(std::string_view text, T* value) {
  if (text.empty()) return false;
  // from_chars accepts no '+', which is what we want: one spelling per number.
  const auto [ptr, error] = std::from_chars(text.data(), text.data() + text.size(), *value);
  return error == std::errc() && ptr == text.data() + text.size();
}

bool ParseDouble(std::string_view text, double* value) {
  if (text.empty()) return false;
  const auto [ptr, error] =
      std::from_chars(text.data(), text.data() + text.size(), *value, std::chars_format::general);
  return error == std::errc() && ptr == text.data() + text.size() && std::isfinite(*value);
}

SerialLineError Fail(SerialLineError error, int field, SerialLineDiagnosis* diagnosis) {
  if (diagnosis != nullptr) diagnosis->field = field;
  return error;
}

std::size_t Finish(std::span<char> out, int written) {
  // `written` covers "$...." without the checksum; append "*XXXX\r\n".
  if (written <= 0 || static_cast<std::size_t>(written) + 7 >= out.size()) return 0;
  const std::uint16_t crc =
      SerialCrc16(std::span<const char>(out.data() + 1, static_cast<std::size_t>(written) - 1));
  const int tail = std::snprintf(out.data() + written,
                                 out.size() - static_cast<std::size_t>(written), "*%04X\r\n", crc);
  return static_cast<std::size_t>(written) + static_cast<std::size_t>(tail);
}

}  // namespace

const char* SerialLineErrorName(SerialLineError error) {
  switch (error) {
    case SerialLineError::kOk:
      return "ok";
    case SerialLineError::kNoStart:
      return "does not start with '$'";
    case SerialLineError::kNoChecksum:
      return "no '*XXXX' checksum at the end";
    case SerialLineError::kChecksumMismatch:
      return "checksum mismatch";
    case SerialLineError::kUnknownType:
      return "unknown line type (expected $FCS or $FCH)";
    case SerialLineError::kFieldCount:
      return "wrong number of fields (a sample has 10, a header 4)";
    case SerialLineError::kBadNumber:
      return "a field is not a number";
    case SerialLineError::kOutOfRange:
      return "a field is out of range";
    case SerialLineError::kBadVersion:
      return "unsupported protocol version (expected 1)";
    case SerialLineError::kBadGaugeCount:
      return "wrong gauge count (expected 8)";
  }
  return "unknown error";
}

namespace {

// CRC-16/CCITT-FALSE a byte at a time: entry b is the bitwise algorithm's register after shifting
// b through a zero register (a board may use the bitwise form; the test checks both agree).
constexpr std::array<std::uint16_t, 256> kCrcTable = [] {
  std::array<std::uint16_t, 256> table{};
  for (int b = 0; b < 256; ++b) {
    auto crc = static_cast<std::uint16_t>(b << 8);
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) != 0 ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021)
                                : static_cast<std::uint16_t>(crc << 1);
    }
    table[static_cast<std::size_t>(b)] = crc;
  }
  return table;
}();

}  // namespace

std::uint16_t SerialCrc16(std::span<const char> bytes) {
  std::uint16_t crc = 0xFFFF;
  for (const char c : bytes) {
    const auto index = static_cast<std::uint8_t>((crc >> 8) ^ static_cast<std::uint8_t>(c));
    crc = static_cast<std::uint16_t>((crc << 8) ^ kCrcTable[index]);
  }
  return crc;
}

SerialLineError ParseSerialLine(std::string_view line, SerialLine* out,
                                SerialLineDiagnosis* diagnosis) {
  if (line.empty() || line.front() != '$') return Fail(SerialLineError::kNoStart, -1, diagnosis);
  if (line.size() < 6 || line[line.size() - 5] != '*') {
    return Fail(SerialLineError::kNoChecksum, -1, diagnosis);
  }
  int stated = 0;
  for (std::size_t i = line.size() - 4; i < line.size(); ++i) {
    const int digit = HexDigit(line[i]);
    if (digit < 0) return Fail(SerialLineError::kNoChecksum, -1, diagnosis);
    stated = stated * 16 + digit;
  }
  const std::string_view body = line.substr(1, line.size() - 6);
  const std::uint16_t computed = SerialCrc16(body);
  if (computed != stated) {
    if (diagnosis != nullptr) {
      diagnosis->stated = static_cast<std::uint16_t>(stated);
      diagnosis->computed = computed;
    }
    return Fail(SerialLineError::kChecksumMismatch, -1, diagnosis);
  }
  std::string_view fields[12];
  const int count = SplitFields(body, fields, 11);
  if (fields[0] == "FCS") {
    if (count != 2 + 1 + kGaugeCount) return Fail(SerialLineError::kFieldCount, -1, diagnosis);
    SerialLine line_out;
    line_out.kind = SerialLineKind::kSample;
    if (!ParseInteger(fields[1], &line_out.sequence)) {
      return Fail(SerialLineError::kBadNumber, 0, diagnosis);
    }
    if (!ParseInteger(fields[2], &line_out.device_time_us)) {
      return Fail(SerialLineError::kBadNumber, 1, diagnosis);
    }
    for (int g = 0; g < kGaugeCount; ++g) {
      std::int64_t code = 0;
      if (!ParseInteger(fields[3 + g], &code)) {
        return Fail(SerialLineError::kBadNumber, 2 + g, diagnosis);
      }
      if (code < kMinSerialCode || code > kMaxSerialCode) {
        return Fail(SerialLineError::kOutOfRange, 2 + g, diagnosis);
      }
      line_out.codes[static_cast<std::size_t>(g)] = static_cast<std::int32_t>(code);
    }
    *out = line_out;
    return SerialLineError::kOk;
  }
  if (fields[0] == "FCH") {
    if (count != 5) return Fail(SerialLineError::kFieldCount, -1, diagnosis);
    int version = 0;
    int gauges = 0;
    SerialLine line_out;
    line_out.kind = SerialLineKind::kHeader;
    if (!ParseInteger(fields[1], &version)) return Fail(SerialLineError::kBadNumber, 0, diagnosis);
    if (version != kSerialProtocolVersion) return Fail(SerialLineError::kBadVersion, 0, diagnosis);
    if (!ParseInteger(fields[2], &gauges)) return Fail(SerialLineError::kBadNumber, 1, diagnosis);
    if (gauges != kGaugeCount) return Fail(SerialLineError::kBadGaugeCount, 1, diagnosis);
    if (!ParseDouble(fields[3], &line_out.lsb_nv)) {
      return Fail(SerialLineError::kBadNumber, 2, diagnosis);
    }
    if (!(line_out.lsb_nv >= 1e-6 && line_out.lsb_nv <= 1e6)) {
      return Fail(SerialLineError::kOutOfRange, 2, diagnosis);
    }
    if (!ParseInteger(fields[4], &line_out.rate_hz)) {
      return Fail(SerialLineError::kBadNumber, 3, diagnosis);
    }
    if (line_out.rate_hz < 1 || line_out.rate_hz > 100000) {
      return Fail(SerialLineError::kOutOfRange, 3, diagnosis);
    }
    *out = line_out;
    return SerialLineError::kOk;
  }
  return Fail(SerialLineError::kUnknownType, -1, diagnosis);
}

std::size_t FormatSerialSample(std::uint32_t sequence, std::uint64_t device_time_us,
                               const std::array<std::int32_t, kGaugeCount>& codes,
                               std::span<char> out) {
  const int written =
      std::snprintf(out.data(), out.size(), "$FCS,%u,%llu,%d,%d,%d,%d,%d,%d,%d,%d", sequence,
                    static_cast<unsigned long long>(device_time_us), codes[0], codes[1], codes[2],
                    codes[3], codes[4], codes[5], codes[6], codes[7]);
  return Finish(out, written);
}

std::size_t FormatSerialHeader(double lsb_nv, int rate_hz, std::span<char> out) {
  const int written = std::snprintf(out.data(), out.size(), "$FCH,%d,%d,%.17g,%d",
                                    kSerialProtocolVersion, kGaugeCount, lsb_nv, rate_hz);
  return Finish(out, written);
}

}  // namespace facecast::capture::strain
