// The codec against libprotobuf (the independent reference for the wire format) and against the
// quantisation bounds it promises.
#include "facecast/shared/frame_codec.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "frame.pb.h"

namespace facecast {
namespace {

constexpr double kPi = 3.14159265358979323846;

Frame RandomFrame(std::mt19937& rng) {
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  Frame f;
  f.participant_id = rng();
  f.sequence = rng();
  f.capture_time_us = (static_cast<std::uint64_t>(rng()) << 32) | rng();
  for (float& w : f.weights) w = unit(rng);
  for (float& p : f.head.position_m) p = (unit(rng) - 0.5f) * 60.0f;
  float norm = 0;
  for (float& q : f.head.rotation_wxyz) {
    q = normal(rng);
    norm += q * q;
  }
  for (float& q : f.head.rotation_wxyz) q /= std::sqrt(norm);
  f.confidence = unit(rng);
  f.flags = static_cast<std::uint8_t>(rng() & 0x3f);
  return f;
}

double AngleBetweenDegrees(const std::array<float, 4>& a, const std::array<float, 4>& b) {
  double dot = 0;
  for (int i = 0; i < 4; ++i) dot += static_cast<double>(a[i]) * b[i];
  return 2.0 * std::acos(std::min(1.0, std::fabs(dot))) * 180.0 / kPi;
}

TEST(FrameCodec, QuantisationBoundsHoldOverRandomFrames) {
  std::uint32_t seed = 20261213;
  std::printf("seed %u\n", seed);
  std::mt19937 rng(seed);
  double worst_weight = 0, worst_position = 0, worst_angle = 0;
  for (int n = 0; n < 20000; ++n) {
    Frame in = RandomFrame(rng);
    std::uint8_t buffer[kMaxFramePayloadBytes];
    std::size_t size = EncodeFrame(in, buffer);
    ASSERT_GT(size, 0u);
    ASSERT_LE(size, kMaxFramePayloadBytes);
    Frame out;
    ASSERT_EQ(DecodeFrame({buffer, size}, &out), DecodeError::kNone);
    EXPECT_EQ(out.participant_id, in.participant_id);
    EXPECT_EQ(out.sequence, in.sequence);
    EXPECT_EQ(out.capture_time_us, in.capture_time_us);
    EXPECT_EQ(out.flags, in.flags);
    EXPECT_LE(std::fabs(out.confidence - in.confidence), 0.5f / 255.0f + 1e-6f);
    for (int i = 0; i < kChannelCount; ++i) {
      worst_weight =
          std::max(worst_weight, static_cast<double>(std::fabs(out.weights[i] - in.weights[i])));
    }
    for (int i = 0; i < 3; ++i) {
      worst_position =
          std::max(worst_position,
                   static_cast<double>(std::fabs(out.head.position_m[i] - in.head.position_m[i])));
    }
    worst_angle =
        std::max(worst_angle, AngleBetweenDegrees(in.head.rotation_wxyz, out.head.rotation_wxyz));
  }
  std::printf("worst errors: weight %.6f (bound %.6f), position %.3f mm, rotation %.4f deg\n",
              worst_weight, 1.0 / 1023, worst_position * 1000, worst_angle);
  EXPECT_LE(worst_weight, 1.0 / 1023);
  EXPECT_LE(worst_weight, 0.5 / 1023 + 1e-6) << "rounding gives half a step";
  EXPECT_LE(worst_position, 0.001);
  EXPECT_LE(worst_angle, 0.1);
}

TEST(FrameCodec, WorstCaseSizeIsTheDocumentedMaximum) {
  Frame f;
  f.participant_id = 0xffffffffu;
  f.sequence = 0xffffffffu;
  f.capture_time_us = ~0ull;
  f.weights.fill(1.0f);
  f.head.position_m = {-40.0f, 40.0f, 1.0f};
  f.head.rotation_wxyz = {0.5f, 0.5f, 0.5f, 0.5f};
  f.confidence = 1.0f;
  f.flags = 0xff;
  std::uint8_t buffer[128];
  EXPECT_EQ(EncodeFrame(f, buffer), kMaxFramePayloadBytes);
  EXPECT_EQ(EncodeFrame(f, {buffer, kMaxFramePayloadBytes - 1}), 0u) << "too small an output";
  Frame out;
  ASSERT_EQ(DecodeFrame({buffer, kMaxFramePayloadBytes}, &out), DecodeError::kNone);
  EXPECT_NEAR(out.head.position_m[0], -32.767f, 1e-4f) << "position clamps to int16 mm";
  EXPECT_EQ(out.flags, 0x3f) << "flags beyond the six defined bits are dropped";
}

TEST(FrameCodec, BytesAreExactlyWhatLibprotobufWrites) {
  std::mt19937 rng(7);
  for (int n = 0; n < 2000; ++n) {
    Frame in = RandomFrame(rng);
    if (n % 5 == 0)
      in.participant_id = 0, in.sequence = 0, in.capture_time_us = 0, in.confidence = 0,
      in.flags = 0;
    std::uint8_t buffer[kMaxFramePayloadBytes];
    std::size_t size = EncodeFrame(in, buffer);
    ASSERT_GT(size, 0u);

    wire::FramePayload message;
    ASSERT_TRUE(message.ParseFromArray(buffer, static_cast<int>(size)));
    EXPECT_EQ(message.participant(), in.participant_id);
    EXPECT_EQ(message.sequence(), in.sequence);
    EXPECT_EQ(message.capture_time_us(), in.capture_time_us);
    ASSERT_EQ(message.weights().size(), 35u);
    // Independent unpacking of the 10-bit codes from the bytes libprotobuf handed back.
    for (int i = 0; i < kChannelCount; ++i) {
      unsigned code = 0;
      for (int b = 0; b < 10; ++b) {
        int bit = 10 * i + b;
        if (static_cast<unsigned char>(message.weights()[bit / 8]) & (1u << (bit % 8)))
          code |= 1u << b;
      }
      EXPECT_EQ(code, static_cast<unsigned>(std::lround(in.weights[i] * 1023.0f)))
          << "channel " << i;
    }
    EXPECT_EQ(message.pose().size(), 11u);
    EXPECT_EQ(message.status() >> 8, in.flags);

    std::string reference;
    ASSERT_TRUE(message.SerializeToString(&reference));
    ASSERT_EQ(reference.size(), size);
    EXPECT_EQ(0, std::memcmp(reference.data(), buffer, size)) << "frame " << n;
  }
}

TEST(FrameCodec, ReadsWhatLibprotobufWritesAndSkipsUnknownFields) {
  wire::FramePayload message;
  message.set_participant(42);
  message.set_sequence(7);
  message.set_capture_time_us(123456789);
  std::string weights(35, '\0');
  weights[0] = static_cast<char>(0xff);  // With bits 8-9 below, channel 0 code = 0x3ff -> 1.0.
  weights[1] = 0x0f;  // Bits 8-9 finish channel 0; bits 10-11 make channel 1 = 3.
  message.set_weights(weights);
  std::string pose(11, '\0');  // Position 0; largest = w; the other three codes -> 0.
  // Code 2047 (0x7ff) is exactly 0 for x, y, z: set bits 0-10 of each 12-bit field at 50, 62, 74.
  for (int field : {50, 62, 74}) {
    for (int bit = field; bit < field + 11; ++bit) {
      pose[bit / 8] = static_cast<char>(pose[bit / 8] | (1 << (bit % 8)));
    }
  }
  message.set_pose(pose);
  message.set_status(255 | (kLowerFaceLost << 8));
  std::string bytes;
  ASSERT_TRUE(message.SerializeToString(&bytes));
  bytes += std::string("\xa0\x06\x05", 3);    // Field 100, varint 5: unknown, skipped.
  bytes += std::string("\xaa\x06\x02hi", 5);  // Field 101, bytes "hi".
  Frame out;
  ASSERT_EQ(DecodeFrame({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, &out),
            DecodeError::kNone);
  EXPECT_EQ(out.participant_id, 42u);
  EXPECT_EQ(out.sequence, 7u);
  EXPECT_EQ(out.capture_time_us, 123456789u);
  EXPECT_FLOAT_EQ(out.weights[0], 1.0f);
  EXPECT_FLOAT_EQ(out.weights[1], 3.0f / 1023.0f);
  EXPECT_FLOAT_EQ(out.confidence, 1.0f);
  EXPECT_EQ(out.flags, kLowerFaceLost);
  EXPECT_EQ(out.head.rotation_wxyz, (std::array<float, 4>{1, 0, 0, 0})) << "identity is exact";

  // And the encoder writes the same pose bytes for the identity.
  Frame still;
  std::uint8_t buffer[kMaxFramePayloadBytes];
  std::size_t size = EncodeFrame(still, buffer);
  wire::FramePayload parsed;
  ASSERT_TRUE(parsed.ParseFromArray(buffer, static_cast<int>(size)));
  EXPECT_EQ(parsed.pose(), pose);
}

std::vector<std::uint8_t> Bytes(std::initializer_list<int> values) {
  std::vector<std::uint8_t> out;
  for (int v : values) out.push_back(static_cast<std::uint8_t>(v));
  return out;
}

TEST(FrameCodec, RejectsMalformedPayloadsWithAReason) {
  Frame frame;
  std::uint8_t good[kMaxFramePayloadBytes];
  Frame sample;
  sample.participant_id = 3;
  sample.confidence = 0.0f;  // No status field: the payload ends with the required pose.
  std::size_t size = EncodeFrame(sample, good);
  for (std::size_t cut = 0; cut < size; ++cut) {
    EXPECT_NE(DecodeFrame({good, cut}, &frame), DecodeError::kNone) << "cut at " << cut;
  }
  struct Case {
    std::vector<std::uint8_t> bytes;
    DecodeError error;
  };
  std::vector<Case> cases = {
      {Bytes({0x0d, 0x01}), DecodeError::kTruncated},      // fixed32 cut short
      {Bytes({0x00, 0x00}), DecodeError::kBadWireType},    // field 0
      {Bytes({0x0b}), DecodeError::kBadWireType},          // group start
      {Bytes({0x08, 0x01}), DecodeError::kWrongWireType},  // participant as varint
      {Bytes({0x10, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f}),
       DecodeError::kBadVarint},
      {Bytes({0x10, 0x80, 0x80, 0x80, 0x80, 0x10}), DecodeError::kOutOfRange},  // sequence 2^32
      {Bytes({0x22, 0x01, 0x00}), DecodeError::kBadWeightsLength},
      {Bytes({0x2a, 0x02, 0x00, 0x00}), DecodeError::kBadPoseLength},
      {Bytes({0x22, 0x7f}), DecodeError::kTruncated},               // length past the end
      {Bytes({0x30, 0x80, 0x80, 0x01}), DecodeError::kOutOfRange},  // status 2^14
      {Bytes({0x38, 0x01}), DecodeError::kUnknownSchema},
      {Bytes({0x10, 0x01, 0x10, 0x02}), DecodeError::kDuplicateField},
      {Bytes({0x10, 0x01}), DecodeError::kMissingField},
      {Bytes({}), DecodeError::kMissingField},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(DecodeFrame(c.bytes, &frame), c.error) << ToString(c.error);
  }
  // A pose whose three small components are all at the extreme is not a unit quaternion.
  std::vector<std::uint8_t> bad_pose(good, good + size);
  for (std::size_t i = 0; i + 12 < size; ++i) {
    if (bad_pose[i] == 0x2a && bad_pose[i + 1] == 11) {
      for (int k = 6; k < 11; ++k) bad_pose[i + 2 + k] = 0xff;
      bad_pose[i + 2 + 10] = 0x3f;  // Keep bits 86-87 zero.
    }
  }
  EXPECT_EQ(DecodeFrame(bad_pose, &frame), DecodeError::kBadRotation);

  // Values the encoder never writes: position -32768 mm (found by libFuzzer: it re-encoded as
  // -32767) and rotation code 4095.
  wire::FramePayload message;
  message.set_weights(std::string(35, '\0'));
  std::string pose(11, '\0');
  pose[0] = 0x00;
  pose[1] = static_cast<char>(0x80);
  message.set_pose(pose);
  std::string bytes = message.SerializeAsString();
  EXPECT_EQ(
      DecodeFrame({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, &frame),
      DecodeError::kOutOfRange);
  pose.assign(11, '\0');
  for (int bit = 50; bit < 62; ++bit)
    pose[bit / 8] = static_cast<char>(pose[bit / 8] | (1 << (bit % 8)));
  message.set_pose(pose);
  bytes = message.SerializeAsString();
  EXPECT_EQ(
      DecodeFrame({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, &frame),
      DecodeError::kBadRotation);

  // Pose bits 86-87 are padding: a reader rejects a non-zero value, and says so (PROTOCOL.md).
  for (int bit : {86, 87}) {
    pose.assign(11, '\0');
    pose[6] = static_cast<char>(0xfc);  // A valid identity rotation: three codes 2047 ...
    pose[7] = static_cast<char>(0xdf);
    pose[8] = static_cast<char>(0xff);
    pose[9] = static_cast<char>(0xfd);
    pose[10] = static_cast<char>(0x1f);
    message.set_pose(pose);
    bytes = message.SerializeAsString();
    ASSERT_EQ(
        DecodeFrame({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, &frame),
        DecodeError::kNone);
    pose[bit / 8] = static_cast<char>(pose[bit / 8] | (1 << (bit % 8)));  // ... and one bit set.
    message.set_pose(pose);
    bytes = message.SerializeAsString();
    const DecodeError e =
        DecodeFrame({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, &frame);
    EXPECT_EQ(e, DecodeError::kBadPosePadding) << bit;
    EXPECT_EQ(ToString(e), "pose bits 86-87 (padding) are not zero");
  }
}

// The rounding rule PROTOCOL.md states: single-precision products, rounded half away from zero
// (std::round on the float), against the quantisers, over random and tie-prone inputs.
TEST(FrameCodec, QuantisersRoundTheFloatProductHalfAwayFromZero) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f), metres(-40.0f, 40.0f);
  for (int i = 0; i < 200000; ++i) {
    const float w = i < 2046 ? static_cast<float>(i) / 2046.0f : unit(rng);  // Half-codes too.
    EXPECT_EQ(QuantizeWeight(w), static_cast<std::uint16_t>(std::round(w * 1023.0f))) << w;
    const float m = i < 2000 ? (static_cast<float>(i) - 1000.0f) * 0.0005f : metres(rng);
    const float mm = std::clamp(m * 1000.0f, -32767.0f, 32767.0f);
    EXPECT_EQ(QuantizePositionMm(m), static_cast<std::int16_t>(std::round(mm))) << m;
  }
  EXPECT_EQ(QuantizeWeight(0.5f), 512);  // 511.5 exactly: away from zero.
}

TEST(FrameCodec, QuantisersClampHostileValues) {
  EXPECT_EQ(QuantizeWeight(std::nanf("")), 0);
  EXPECT_EQ(QuantizeWeight(-3.0f), 0);
  EXPECT_EQ(QuantizeWeight(7.0f), 1023);
  EXPECT_EQ(QuantizeWeight(0.5f), 512);
  EXPECT_EQ(QuantizePositionMm(1e9f), 32767);
  EXPECT_EQ(QuantizePositionMm(-std::numeric_limits<float>::infinity()), 0);
  Frame f;
  f.head.rotation_wxyz = {0, 0, 0, 0};  // Degenerate: encoded as identity.
  f.weights[0] = std::nanf("");
  std::uint8_t buffer[kMaxFramePayloadBytes];
  std::size_t size = EncodeFrame(f, buffer);
  Frame out;
  ASSERT_EQ(DecodeFrame({buffer, size}, &out), DecodeError::kNone);
  EXPECT_NEAR(out.head.rotation_wxyz[0], 1.0f, 1e-6f);
  EXPECT_EQ(out.weights[0], 0.0f);
}

}  // namespace
}  // namespace facecast
