#include "facecast/capture/strain/datagram.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <string>
#include <vector>

namespace facecast::capture::strain {
namespace {

std::string Hex(std::span<const std::uint8_t> bytes) {
  std::string out;
  char b[4];
  for (auto v : bytes) {
    std::snprintf(b, sizeof b, "%02x", v);
    out += b;
  }
  return out;
}

StrainDatagram Vector() {
  StrainDatagram d;
  d.sequence = 0x01020304;
  d.device_time_us = 0x1122334455667788ull;
  d.codes = {0, 1, -1, 8388607, -8388608, 1000, -1000, 123456};
  return d;
}

// The test vector written in README.md.
constexpr const char* kVectorHex =
    "46435347"
    "01"
    "08"
    "0000"
    "04030201"
    "8877665544332211"
    "00000000"
    "01000000"
    "ffffffff"
    "ffff7f00"
    "000080ff"
    "e8030000"
    "18fcffff"
    "40e20100";

TEST(Datagram, MatchesTheDocumentedTestVector) {
  std::array<std::uint8_t, kDatagramSize> bytes{};
  EncodeDatagram(Vector(), bytes);
  EXPECT_EQ(Hex(bytes), kVectorHex);
  StrainDatagram back;
  ASSERT_EQ(DecodeDatagram(bytes, &back), DatagramError::kOk);
  EXPECT_EQ(back.sequence, Vector().sequence);
  EXPECT_EQ(back.device_time_us, Vector().device_time_us);
  EXPECT_EQ(back.codes, Vector().codes);
}

TEST(Datagram, RejectsEachMalformation) {
  std::array<std::uint8_t, kDatagramSize> good{};
  EncodeDatagram(Vector(), good);
  StrainDatagram out;
  auto with = [&](int offset, std::uint8_t value) {
    auto b = good;
    b[offset] = value;
    return DecodeDatagram(b, &out);
  };
  EXPECT_EQ(DecodeDatagram(std::span(good.data(), kDatagramSize - 1), &out),
            DatagramError::kWrongSize);
  std::vector<std::uint8_t> longer(good.begin(), good.end());
  longer.push_back(0);
  EXPECT_EQ(DecodeDatagram(longer, &out), DatagramError::kWrongSize);
  EXPECT_EQ(with(0, 'X'), DatagramError::kBadMagic);
  EXPECT_EQ(with(4, 2), DatagramError::kBadVersion);
  EXPECT_EQ(with(5, 7), DatagramError::kBadGaugeCount);
  EXPECT_EQ(with(7, 1), DatagramError::kBadFlags);
  EXPECT_EQ(with(23, 0x01), DatagramError::kCodeOutOfRange);  // Code 0 becomes 2^24.
}

TEST(Datagram, RandomBytesNeverCrashAndRarelyDecode) {
  std::mt19937_64 rng(42);
  std::vector<std::uint8_t> bytes;
  StrainDatagram out;
  int decoded = 0;
  for (int i = 0; i < 20000; ++i) {
    bytes.resize(rng() % 80);
    for (auto& b : bytes) b = static_cast<std::uint8_t>(rng());
    if (DecodeDatagram(bytes, &out) == DatagramError::kOk) ++decoded;
  }
  EXPECT_EQ(decoded, 0);
}

TEST(Datagram, VoltsCodesRoundTrip) {
  BridgeConfig bridge;
  for (std::int32_t code : {0, 1, -1, 4242, -8388608, 8388607}) {
    EXPECT_EQ(VoltsToCode(CodeToVolts(code, bridge), bridge), code);
  }
  EXPECT_EQ(VoltsToCode(1.0, bridge), 8388607);  // Beyond full scale: clamped.
  EXPECT_NEAR(CodeToVolts(8388607, bridge), bridge.full_scale_v(), 2 * bridge.lsb_v());
}

}  // namespace
}  // namespace facecast::capture::strain
