// The serial strain board's line protocol (capture/strain/README.md, "Serial strain board"):
// the CRC against the published check value, the README's example lines, round trips and every
// malformation.
#include "facecast/capture/strain/serial_line.h"

#include <gtest/gtest.h>

#include <array>
#include <string>

namespace facecast::capture::strain {
namespace {

std::string Line(std::string_view body, std::uint16_t crc) {
  char tail[8];
  std::snprintf(tail, sizeof tail, "*%04X", crc);
  return "$" + std::string(body) + tail;
}
std::string Line(std::string_view body) {
  return Line(body, SerialCrc16({body.data(), body.size()}));
}

TEST(SerialLineTest, CrcMatchesTheCcittFalseCheckValue) {
  // CRC-16/CCITT-FALSE of "123456789" is 0x29B1 (the catalogue's check value).
  const std::string check = "123456789";
  EXPECT_EQ(SerialCrc16({check.data(), check.size()}), 0x29B1);
  EXPECT_EQ(SerialCrc16({}), 0xFFFF);
  // The table-driven implementation against the bitwise definition, on every byte value and on
  // random strings.
  const auto bitwise = [](std::string_view bytes) {
    std::uint16_t crc = 0xFFFF;
    for (const char c : bytes) {
      crc ^= static_cast<std::uint16_t>(static_cast<std::uint8_t>(c) << 8);
      for (int bit = 0; bit < 8; ++bit) {
        crc = (crc & 0x8000) != 0 ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021)
                                  : static_cast<std::uint16_t>(crc << 1);
      }
    }
    return crc;
  };
  std::string all;
  for (int b = 0; b < 256; ++b) {
    const char c = static_cast<char>(b);
    EXPECT_EQ(SerialCrc16({&c, 1}), bitwise({&c, 1})) << b;
    all += c;
  }
  EXPECT_EQ(SerialCrc16({all.data(), all.size()}), bitwise(all));
}

TEST(SerialLineTest, ParsesTheReadmeExamples) {
  // The README's lines; their CRCs were computed with Python's binascii.crc_hqx(data, 0xFFFF).
  SerialLine line;
  ASSERT_EQ(
      ParseSerialLine("$FCS,1234,5678901,0,1,-1,8388607,-8388608,1000,-1000,123456*8314", &line),
      SerialLineError::kOk);
  EXPECT_EQ(line.kind, SerialLineKind::kSample);
  EXPECT_EQ(line.sequence, 1234u);
  EXPECT_EQ(line.device_time_us, 5678901u);
  const std::array<std::int32_t, 8> codes = {0, 1, -1, 8388607, -8388608, 1000, -1000, 123456};
  EXPECT_EQ(line.codes, codes);
  ASSERT_EQ(ParseSerialLine("$FCH,1,8,1.53668,80*494D", &line), SerialLineError::kOk);
  EXPECT_EQ(line.kind, SerialLineKind::kHeader);
  EXPECT_DOUBLE_EQ(line.lsb_nv, 1.53668);
  EXPECT_EQ(line.rate_hz, 80);
  // Lower-case hex digits are accepted too.
  EXPECT_EQ(ParseSerialLine("$FCH,1,8,11.5740741,100*1e53", &line), SerialLineError::kOk);
}

TEST(SerialLineTest, FormatRoundTripsAtTheExtremes) {
  std::array<char, kMaxSerialLine> buffer{};
  const std::array<std::int32_t, 8> codes = {kMinSerialCode, kMaxSerialCode, kMinSerialCode,
                                             kMaxSerialCode, kMinSerialCode, kMaxSerialCode,
                                             kMinSerialCode, kMaxSerialCode};
  const std::size_t n = FormatSerialSample(0xFFFFFFFFu, 0xFFFFFFFFFFFFFFFFull, codes, buffer);
  ASSERT_GT(n, 0u);
  ASSERT_LE(n, 115u);  // The README's bound on a line.
  const std::string text(buffer.data(), n);
  ASSERT_EQ(text.substr(text.size() - 2), "\r\n");
  SerialLine line;
  ASSERT_EQ(ParseSerialLine(std::string_view(text).substr(0, text.size() - 2), &line),
            SerialLineError::kOk)
      << text;
  EXPECT_EQ(line.sequence, 0xFFFFFFFFu);
  EXPECT_EQ(line.device_time_us, 0xFFFFFFFFFFFFFFFFull);
  EXPECT_EQ(line.codes, codes);

  const std::size_t h = FormatSerialHeader(11.565685272216797, 100, buffer);
  ASSERT_GT(h, 0u);
  ASSERT_EQ(ParseSerialLine(std::string_view(buffer.data(), h - 2), &line), SerialLineError::kOk);
  EXPECT_EQ(line.lsb_nv, 11.565685272216797);  // %.17g: exact.
  // Too small a buffer gives 0, never a cut line.
  std::array<char, 20> small{};
  EXPECT_EQ(FormatSerialSample(1, 2, codes, small), 0u);
}

TEST(SerialLineTest, EveryMalformationHasItsError) {
  SerialLine line;
  SerialLineDiagnosis why;
  EXPECT_EQ(ParseSerialLine("", &line), SerialLineError::kNoStart);
  EXPECT_EQ(ParseSerialLine("FCS,1,2,0,0,0,0,0,0,0,0*0000", &line), SerialLineError::kNoStart);
  EXPECT_EQ(ParseSerialLine("$FCS,1,2,0,0,0,0,0,0,0,0", &line), SerialLineError::kNoChecksum);
  EXPECT_EQ(ParseSerialLine("$FCS,1,2,0,0,0,0,0,0,0,0*12G4", &line), SerialLineError::kNoChecksum);
  EXPECT_EQ(ParseSerialLine("$*", &line), SerialLineError::kNoChecksum);

  const std::string good = Line("FCS,7,700,1,2,3,4,5,6,7,8");
  ASSERT_EQ(ParseSerialLine(good, &line), SerialLineError::kOk);
  std::string flipped = good;
  flipped[6] = '8';  // "FCS,8,..." with 7's checksum.
  ASSERT_EQ(ParseSerialLine(flipped, &line, &why), SerialLineError::kChecksumMismatch);
  EXPECT_EQ(why.stated, SerialCrc16({good.data() + 1, good.size() - 6}));
  EXPECT_EQ(why.computed, SerialCrc16({flipped.data() + 1, flipped.size() - 6}));
  EXPECT_NE(why.stated, why.computed);

  EXPECT_EQ(ParseSerialLine(Line("FCX,7,700,1,2,3,4,5,6,7,8"), &line),
            SerialLineError::kUnknownType);
  EXPECT_EQ(ParseSerialLine(Line("FCS,7,700,1,2,3,4,5,6,7"), &line), SerialLineError::kFieldCount);
  EXPECT_EQ(ParseSerialLine(Line("FCS,7,700,1,2,3,4,5,6,7,8,9"), &line),
            SerialLineError::kFieldCount);
  EXPECT_EQ(ParseSerialLine(Line("FCS,7,700,1,2,3,4,5,6,7,8,9,10,11,12,13"), &line),
            SerialLineError::kFieldCount);
  EXPECT_EQ(ParseSerialLine(Line("FCH,1,8,1.5"), &line), SerialLineError::kFieldCount);

  why = {};
  EXPECT_EQ(ParseSerialLine(Line("FCS,-7,700,1,2,3,4,5,6,7,8"), &line, &why),
            SerialLineError::kBadNumber);
  EXPECT_EQ(why.field, 0);
  EXPECT_EQ(ParseSerialLine(Line("FCS,7,70x,1,2,3,4,5,6,7,8"), &line, &why),
            SerialLineError::kBadNumber);
  EXPECT_EQ(why.field, 1);
  EXPECT_EQ(ParseSerialLine(Line("FCS,7,700,1,2,3,4,5,6,+7,8"), &line, &why),
            SerialLineError::kBadNumber);
  EXPECT_EQ(why.field, 8);
  EXPECT_EQ(ParseSerialLine(Line("FCS,7,700,1,,3,4,5,6,7,8"), &line, &why),
            SerialLineError::kBadNumber);
  EXPECT_EQ(why.field, 3);
  EXPECT_EQ(ParseSerialLine(Line("FCS,4294967296,700,1,2,3,4,5,6,7,8"), &line, &why),
            SerialLineError::kBadNumber);
  EXPECT_EQ(ParseSerialLine(Line("FCS,7,700,1,2,3,4,5,6,7,8388608"), &line, &why),
            SerialLineError::kOutOfRange);
  EXPECT_EQ(why.field, 9);
  EXPECT_EQ(ParseSerialLine(Line("FCS,7,700,-8388609,2,3,4,5,6,7,8"), &line, &why),
            SerialLineError::kOutOfRange);
  EXPECT_EQ(why.field, 2);

  EXPECT_EQ(ParseSerialLine(Line("FCH,2,8,1.5,100"), &line), SerialLineError::kBadVersion);
  EXPECT_EQ(ParseSerialLine(Line("FCH,1,4,1.5,100"), &line), SerialLineError::kBadGaugeCount);
  EXPECT_EQ(ParseSerialLine(Line("FCH,1,8,0,100"), &line), SerialLineError::kOutOfRange);
  EXPECT_EQ(ParseSerialLine(Line("FCH,1,8,-1.5,100"), &line), SerialLineError::kOutOfRange);
  EXPECT_EQ(ParseSerialLine(Line("FCH,1,8,nan,100"), &line), SerialLineError::kBadNumber);
  EXPECT_EQ(ParseSerialLine(Line("FCH,1,8,inf,100"), &line), SerialLineError::kBadNumber);
  EXPECT_EQ(ParseSerialLine(Line("FCH,1,8,1.5,0"), &line), SerialLineError::kOutOfRange);
  // A failed parse leaves *out untouched.
  line.sequence = 99;
  EXPECT_NE(ParseSerialLine(Line("FCS,7,700,1,2,3,4,5,6,7,x"), &line), SerialLineError::kOk);
  EXPECT_EQ(line.sequence, 99u);
  for (auto e : {SerialLineError::kNoStart, SerialLineError::kChecksumMismatch,
                 SerialLineError::kBadGaugeCount}) {
    EXPECT_GT(std::string(SerialLineErrorName(e)).size(), 5u);
  }
}

}  // namespace
}  // namespace facecast::capture::strain
