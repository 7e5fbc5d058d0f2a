// The head-pose datagram and its receiver (capture/pose/README.md): the test vector (bytes from
// Python's struct.pack, an independent encoder), every malformation, random buffers, and a real
// loopback socket with stale, lost, restarted and hostile datagrams.
#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "facecast/capture/pose/datagram.h"
#include "facecast/capture/pose/receiver.h"
#include "facecast/shared/log.h"

namespace facecast::capture::pose {
namespace {

using std::chrono::milliseconds;

std::vector<std::uint8_t> Hex(const std::string& text) {
  std::vector<std::uint8_t> bytes;
  std::string digits;
  for (char c : text) {
    if (c != ' ') digits += c;
  }
  for (std::size_t i = 0; i + 1 < digits.size(); i += 2) {
    bytes.push_back(static_cast<std::uint8_t>(std::stoi(digits.substr(i, 2), nullptr, 16)));
  }
  return bytes;
}

// struct.pack('<4sBBHIQ3f4f', b'FCPS', 1, 1, 0, 0x01020304, 0x1122334455667788,
//             0.25, -1.5, 2.0, 0.0, 0.6, 0.0, 0.8)
const char* kVector =
    "46435053 01 01 0000 04030201 8877665544332211 "
    "0000803e 0000c0bf 00000040 00000000 9a99193f 00000000 cdcc4c3f";

PoseDatagram VectorPose() {
  PoseDatagram d;
  d.sequence = 0x01020304;
  d.time_us = 0x1122334455667788ull;
  d.tracked = true;
  d.position = {0.25f, -1.5f, 2.0f};
  d.orientation = Eigen::Quaternionf(0.8f, 0.0f, 0.6f, 0.0f);  // (w, x, y, z)
  return d;
}

TEST(PoseDatagramTest, MatchesTheTestVector) {
  const auto expected = Hex(kVector);
  ASSERT_EQ(expected.size(), kPoseDatagramSize);
  std::array<std::uint8_t, kPoseDatagramSize> bytes{};
  EncodePoseDatagram(VectorPose(), bytes);
  EXPECT_EQ(std::vector<std::uint8_t>(bytes.begin(), bytes.end()), expected);
  PoseDatagram d;
  ASSERT_EQ(DecodePoseDatagram(expected, &d), PoseDatagramError::kOk);
  EXPECT_EQ(d.sequence, 0x01020304u);
  EXPECT_EQ(d.time_us, 0x1122334455667788ull);
  EXPECT_TRUE(d.tracked);
  EXPECT_EQ(d.position, Eigen::Vector3f(0.25f, -1.5f, 2.0f));
  EXPECT_NEAR(d.orientation.w(), 0.8f, 1e-6);
  EXPECT_NEAR(d.orientation.y(), 0.6f, 1e-6);
  // A rotation of 2·acos(0.8) = 73.74° about +y.
  EXPECT_NEAR(Eigen::AngleAxisf(d.orientation).angle(), 2 * std::acos(0.8), 1e-5);
}

TEST(PoseDatagramTest, RejectsEachMalformation) {
  const auto good = Hex(kVector);
  PoseDatagram d;
  auto with = [&good](std::size_t at, std::uint8_t value) {
    auto bytes = good;
    bytes[at] = value;
    return bytes;
  };
  auto with_float = [&good](std::size_t at, float value) {
    auto bytes = good;
    std::memcpy(bytes.data() + at, &value, 4);
    return bytes;
  };
  EXPECT_EQ(DecodePoseDatagram(std::span(good.data(), 47), &d), PoseDatagramError::kWrongSize);
  auto longer = good;
  longer.push_back(0);
  EXPECT_EQ(DecodePoseDatagram(longer, &d), PoseDatagramError::kWrongSize);
  EXPECT_EQ(DecodePoseDatagram({}, &d), PoseDatagramError::kWrongSize);
  EXPECT_EQ(DecodePoseDatagram(with(0, 'X'), &d), PoseDatagramError::kBadMagic);
  EXPECT_EQ(DecodePoseDatagram(with(4, 2), &d), PoseDatagramError::kBadVersion);
  EXPECT_EQ(DecodePoseDatagram(with(5, 0x03), &d), PoseDatagramError::kBadFlags);
  EXPECT_EQ(DecodePoseDatagram(with(7, 0x01), &d), PoseDatagramError::kBadFlags);
  EXPECT_EQ(DecodePoseDatagram(with_float(20, NAN), &d), PoseDatagramError::kNotFinite);
  EXPECT_EQ(DecodePoseDatagram(with_float(44, INFINITY), &d), PoseDatagramError::kNotFinite);
  EXPECT_EQ(DecodePoseDatagram(with_float(28, 1500.0f), &d), PoseDatagramError::kBadPosition);
  EXPECT_EQ(DecodePoseDatagram(with_float(44, 0.0f), &d), PoseDatagramError::kBadQuaternion);
  EXPECT_EQ(DecodePoseDatagram(with_float(44, 1.0f), &d), PoseDatagramError::kBadQuaternion);
  // Not tracked is valid; a norm just inside the tolerance is renormalised.
  ASSERT_EQ(DecodePoseDatagram(with(5, 0), &d), PoseDatagramError::kOk);
  EXPECT_FALSE(d.tracked);
  ASSERT_EQ(DecodePoseDatagram(with_float(44, 0.805f), &d), PoseDatagramError::kOk);
  EXPECT_NEAR(d.orientation.norm(), 1.0f, 1e-6);
  // A failed decode leaves *out untouched.
  d.sequence = 7;
  EXPECT_NE(DecodePoseDatagram(with(0, 0), &d), PoseDatagramError::kOk);
  EXPECT_EQ(d.sequence, 7u);
}

TEST(PoseDatagramTest, RandomBuffersNeverDecodeToGarbage) {
  std::mt19937 rng(3);
  int decoded = 0;
  for (int n = 0; n < 20000; ++n) {
    std::vector<std::uint8_t> bytes(rng() % 2 ? kPoseDatagramSize : rng() % 100);
    for (auto& b : bytes) b = static_cast<std::uint8_t>(rng());
    if (n % 2 == 0 && bytes.size() == kPoseDatagramSize) {
      std::memcpy(bytes.data(), "FCPS\x01", 5);  // Past the magic, into the fields.
    }
    PoseDatagram d;
    if (DecodePoseDatagram(bytes, &d) != PoseDatagramError::kOk) continue;
    ++decoded;
    EXPECT_TRUE(d.position.allFinite());
    EXPECT_LE(d.position.norm(), kMaxPositionM);
    EXPECT_NEAR(d.orientation.norm(), 1.0f, 1e-5);
  }
  EXPECT_LT(decoded, 20);  // Random floats almost never make a unit quaternion.
}

TEST(PoseReceiverTest, KeepsTheLatestPoseOverLoopback) {
  SetLogLevel(LogLevel::kError);
  auto receiver = PoseReceiver::Open({});
  ASSERT_TRUE(receiver.ok()) << receiver.message();
  auto sender = PoseSender::Open("127.0.0.1:" + std::to_string((*receiver)->port()));
  ASSERT_TRUE(sender.ok()) << sender.message();
  PoseSample sample;
  EXPECT_FALSE((*receiver)->Latest(&sample));
  EXPECT_FALSE((*receiver)->Receive(milliseconds(20), &sample));

  PoseDatagram pose = VectorPose();
  for (int k = 0; k < 5; ++k) {
    pose.time_us = std::uint64_t{1000} * static_cast<std::uint64_t>(k);
    pose.position.x() = 0.1f * k;
    ASSERT_TRUE((*sender)->Send(pose).ok());
  }
  ASSERT_TRUE((*receiver)->Receive(milliseconds(1000), &sample));
  // Whatever had arrived by then was drained; the newest wins.
  while ((*receiver)->stats().datagrams < 5) (*receiver)->Receive(milliseconds(100), &sample);
  ASSERT_TRUE((*receiver)->Latest(&sample));
  EXPECT_EQ(sample.pose.sequence, 4u);
  EXPECT_EQ(sample.pose.time_us, 4000u);
  EXPECT_FLOAT_EQ(sample.pose.position.x(), 0.4f);
  EXPECT_EQ((*receiver)->stats().accepted, 5u);

  // Stale (older than the latest), a gap, hostile bytes, then a restarted sender.
  (*sender)->set_next_sequence(2);
  ASSERT_TRUE((*sender)->Send(pose).ok());
  (*sender)->set_next_sequence(8);
  ASSERT_TRUE((*sender)->Send(pose).ok());
  std::vector<std::uint8_t> junk(48, 0xAB);
  ASSERT_TRUE((*sender)->SendRaw(junk).ok());
  ASSERT_TRUE((*sender)->SendRaw(std::span(junk.data(), 3)).ok());
  // A restarted sender: its sequence starts again, its clock (XrTime) goes on.
  (*sender)->set_next_sequence(0);
  pose.time_us = 9000;
  ASSERT_TRUE((*sender)->Send(pose).ok());
  // A repeat of that one is stale again.
  (*sender)->set_next_sequence(0);
  ASSERT_TRUE((*sender)->Send(pose).ok());
  // Far behind in sequence space: a restart even with an older clock.
  (*sender)->set_next_sequence(0xFFFFF000u);
  pose.time_us = 10;
  ASSERT_TRUE((*sender)->Send(pose).ok());
  while ((*receiver)->stats().datagrams < 12) (*receiver)->Receive(milliseconds(100), &sample);
  const PoseReceiverStats& stats = (*receiver)->stats();
  EXPECT_EQ(stats.stale, 2u);
  EXPECT_EQ(stats.lost, 3u);  // 5, 6, 7.
  EXPECT_EQ(stats.malformed, 2u);
  EXPECT_EQ(stats.restarts, 2u);
  EXPECT_EQ(stats.accepted, 8u);
  ASSERT_TRUE((*receiver)->Latest(&sample));
  EXPECT_EQ(sample.pose.sequence, 0xFFFFF000u);
  EXPECT_EQ(sample.pose.time_us, 10u);
  SetLogLevel(LogLevel::kInfo);
}

TEST(PoseReceiverTest, SurvivesAFloodOfHostileDatagrams) {
  SetLogLevel(LogLevel::kOff);
  auto receiver = PoseReceiver::Open({});
  ASSERT_TRUE(receiver.ok()) << receiver.message();
  auto sender = PoseSender::Open("127.0.0.1:" + std::to_string((*receiver)->port()));
  ASSERT_TRUE(sender.ok()) << sender.message();
  std::mt19937 rng(11);
  const auto good = Hex(kVector);
  constexpr int kHostile = 3000;
  for (int n = 0; n < kHostile; ++n) {
    std::vector<std::uint8_t> bytes(n % 3 == 0 ? kPoseDatagramSize : rng() % 1500);
    for (auto& b : bytes) b = static_cast<std::uint8_t>(rng());
    if (n % 3 == 0) {
      // A valid header and a corrupted body: the hardest case for the field checks.
      std::memcpy(bytes.data(), good.data(), 20);
      const float nan = std::numeric_limits<float>::quiet_NaN();
      if (n % 2 == 0) std::memcpy(bytes.data() + 20 + 4 * static_cast<std::size_t>(n % 7), &nan, 4);
    }
    ASSERT_TRUE((*sender)->SendRaw(bytes).ok());
    if (n % 20 == 0) (*receiver)->Poll();  // Keep the socket's buffer from overflowing.
  }
  PoseDatagram pose = VectorPose();
  pose.time_us = 0x7FFFFFFFFFFFFFFFull;
  (*sender)->set_next_sequence(0x01020304u + 1000u);
  ASSERT_TRUE((*sender)->Send(pose).ok());
  PoseSample sample;
  for (int i = 0; i < 50 && (*receiver)->stats().datagrams < kHostile + 1; ++i) {
    (*receiver)->Receive(std::chrono::milliseconds(20), &sample);
  }
  const PoseReceiverStats& stats = (*receiver)->stats();
  EXPECT_EQ(stats.datagrams, static_cast<std::uint64_t>(kHostile + 1));
  // Random bytes that happen to decode (a valid header, a unit quaternion by chance) are
  // accepted as poses; whatever was accepted is a valid pose.
  EXPECT_GE(stats.malformed, static_cast<std::uint64_t>(kHostile - 10));
  ASSERT_TRUE((*receiver)->Latest(&sample));
  EXPECT_TRUE(sample.pose.position.allFinite());
  EXPECT_NEAR(sample.pose.orientation.norm(), 1.0f, 1e-5);
  EXPECT_EQ(sample.pose.time_us, 0x7FFFFFFFFFFFFFFFull);  // The valid one, last, won.
  SetLogLevel(LogLevel::kInfo);
}

TEST(PoseReceiverTest, ParsesTheSourceAndSaysWhatIsWrong) {
  std::string host;
  std::uint16_t port = 0;
  ASSERT_TRUE(ParsePoseSource("udp://0.0.0.0:9300", &host, &port).ok());
  EXPECT_EQ(host, "0.0.0.0");
  EXPECT_EQ(port, 9300);
  for (const char* bad :
       {"0.0.0.0:9300", "udp://host:9300", "udp://1.2.3.4:70000", "udp://1.2.3.4"}) {
    const Status status = ParsePoseSource(bad, &host, &port);
    EXPECT_FALSE(status.ok()) << bad;
    // The caller names its flag; the parser says what it expected.
    EXPECT_NE(status.message().find("expected"), std::string::npos) << status.message();
  }
  auto taken = PoseReceiver::Open({});
  ASSERT_TRUE(taken.ok());
  PoseReceiverOptions same;
  same.port = (*taken)->port();
  auto clash = PoseReceiver::Open(same);
  ASSERT_FALSE(clash.ok());
  EXPECT_NE(clash.message().find("cannot bind"), std::string::npos) << clash.message();
}

}  // namespace
}  // namespace facecast::capture::pose
