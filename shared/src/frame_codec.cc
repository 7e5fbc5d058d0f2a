// The FramePayload codec: protobuf wire format written and read by hand so that the per-packet path
// allocates nothing and every read is bounds-checked. The field layout is shared/proto/frame.proto;
// tests check these bytes against libprotobuf's.
#include "facecast/shared/frame_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "facecast/shared/byte_stream.h"

namespace facecast {
namespace {

enum WireType : std::uint8_t { kVarint = 0, kFixed64 = 1, kLengthDelimited = 2, kFixed32 = 5 };
enum Field : std::uint32_t {
  kParticipant = 1,
  kSequence = 2,
  kCaptureTime = 3,
  kWeights = 4,
  kPose = 5,
  kStatus = 6,
  kSchema = 7,
};

constexpr std::size_t kWeightsBytes = (kChannelCount * 10 + 7) / 8;  // 35
constexpr std::size_t kPoseBytes = 11;
constexpr int kRotationBits = 12;
// An even code count would leave 0 between two codes; 4094 as the top code puts 0 exactly at 2047,
// so an unrotated head (the common case) decodes to exactly identity. Code 4095 is invalid.
constexpr std::uint32_t kRotationMax = (1u << kRotationBits) - 2;
constexpr std::uint32_t kStatusLimit = 1u << 14;
constexpr std::uint8_t kKnownFlags = (1u << 6) - 1;
constexpr float kInvSqrt2 = 0.70710678118654752f;
static_assert(kWeightsBytes == 35);

// Little-endian bit packing into a byte array.
void PutBits(std::uint8_t* bytes, std::size_t bit, int count, std::uint32_t value) {
  for (int i = 0; i < count; ++i, ++bit) {
    if (value & (1u << i)) bytes[bit / 8] |= static_cast<std::uint8_t>(1u << (bit % 8));
  }
}
std::uint32_t GetBits(const std::uint8_t* bytes, std::size_t bit, int count) {
  std::uint32_t value = 0;
  for (int i = 0; i < count; ++i, ++bit) {
    if (bytes[bit / 8] & (1u << (bit % 8))) value |= 1u << i;
  }
  return value;
}

// The protobuf primitives over the shared bounded streams (facecast/shared/byte_stream.h).
void Tag(ByteWriter& w, Field field, WireType type) {
  w.Varint((static_cast<std::uint64_t>(field) << 3) | type);
}
void LengthDelimited(ByteWriter& w, std::span<const std::uint8_t> bytes) {
  w.Varint(bytes.size());
  w.Bytes(bytes);
}

DecodeError FromStream(StreamError e) {
  switch (e) {
    case StreamError::kNone:
      return DecodeError::kNone;
    case StreamError::kBadVarint:
      return DecodeError::kBadVarint;
    default:
      return DecodeError::kTruncated;  // The only other error a protobuf read can meet.
  }
}

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> in) : in_(in) {}
  bool done() const { return in_.done(); }
  DecodeError Varint(std::uint64_t* v) { return FromStream(in_.Varint(v)); }
  DecodeError Fixed(int bytes, std::uint64_t* v) { return FromStream(in_.Fixed(bytes, v)); }
  DecodeError Bytes(std::span<const std::uint8_t>* out) {
    return FromStream(in_.LengthDelimited(out));
  }
  // Skips the value of an unknown field of the given wire type.
  DecodeError Skip(std::uint32_t type) {
    std::uint64_t ignored = 0;
    std::span<const std::uint8_t> ignored_bytes;
    switch (type) {
      case kVarint:
        return Varint(&ignored);
      case kFixed64:
        return Fixed(8, &ignored);
      case kLengthDelimited:
        return Bytes(&ignored_bytes);
      case kFixed32:
        return Fixed(4, &ignored);
      default:
        return DecodeError::kBadWireType;
    }
  }

 private:
  ByteReader in_;
};

void PackPose(const HeadPose& pose, std::uint8_t out[kPoseBytes]) {
  std::memset(out, 0, kPoseBytes);
  for (int i = 0; i < 3; ++i) {
    PutBits(out, 16 * static_cast<std::size_t>(i), 16,
            static_cast<std::uint16_t>(QuantizePositionMm(pose.position_m[i])));
  }
  float q[4];
  float norm = 0;
  for (int i = 0; i < 4; ++i) {
    q[i] = std::isfinite(pose.rotation_wxyz[i]) ? pose.rotation_wxyz[i] : 0.0f;
    norm += q[i] * q[i];
  }
  if (!(norm > 1e-12f)) {  // No usable rotation: send identity rather than garbage.
    q[0] = 1;
    q[1] = q[2] = q[3] = 0;
    norm = 1;
  }
  int largest = 0;
  for (int i = 1; i < 4; ++i) {
    if (std::fabs(q[i]) > std::fabs(q[largest])) largest = i;
  }
  // q and -q are the same rotation: make the dropped component positive so it can be rebuilt.
  float scale = (q[largest] < 0 ? -1.0f : 1.0f) / std::sqrt(norm);
  PutBits(out, 48, 2, static_cast<std::uint32_t>(largest));
  std::size_t bit = 50;
  for (int i = 0; i < 4; ++i) {
    if (i == largest) continue;
    float c = std::clamp(q[i] * scale, -kInvSqrt2, kInvSqrt2);
    float unit = (c / kInvSqrt2 + 1.0f) * 0.5f;
    PutBits(out, bit, kRotationBits, static_cast<std::uint32_t>(std::lround(unit * kRotationMax)));
    bit += kRotationBits;
  }
}

DecodeError UnpackPose(std::span<const std::uint8_t> in, HeadPose* pose) {
  if (in.size() != kPoseBytes) return DecodeError::kBadPoseLength;
  const std::uint8_t* bytes = in.data();
  for (int i = 0; i < 3; ++i) {
    auto mm = static_cast<std::int16_t>(
        static_cast<std::uint16_t>(GetBits(bytes, 16 * static_cast<std::size_t>(i), 16)));
    if (mm == -32768) return DecodeError::kOutOfRange;  // The encoder's range is symmetric.
    pose->position_m[i] = static_cast<float>(mm) / 1000.0f;
  }
  if (GetBits(bytes, 86, 2) != 0) return DecodeError::kBadPosePadding;
  int largest = static_cast<int>(GetBits(bytes, 48, 2));
  float sum = 0;
  std::size_t bit = 50;
  for (int i = 0; i < 4; ++i) {
    if (i == largest) continue;
    std::uint32_t code = GetBits(bytes, bit, kRotationBits);
    if (code > kRotationMax) return DecodeError::kBadRotation;
    float unit = static_cast<float>(code) / kRotationMax;
    float c = (unit * 2.0f - 1.0f) * kInvSqrt2;
    pose->rotation_wxyz[i] = c;
    sum += c * c;
    bit += kRotationBits;
  }
  // A valid encoder's three smaller components have squares summing to at most 3/4 (each is at
  // most the largest); anything far beyond that is not a unit quaternion.
  if (sum > 0.76f) return DecodeError::kBadRotation;
  pose->rotation_wxyz[largest] = std::sqrt(1.0f - sum);
  return DecodeError::kNone;
}

}  // namespace

std::string_view ToString(DecodeError error) {
  switch (error) {
    case DecodeError::kNone:
      return "ok";
    case DecodeError::kTruncated:
      return "truncated";
    case DecodeError::kBadVarint:
      return "bad varint";
    case DecodeError::kBadWireType:
      return "bad wire type or field number";
    case DecodeError::kWrongWireType:
      return "wrong wire type for a known field";
    case DecodeError::kBadWeightsLength:
      return "weights field is not 35 bytes";
    case DecodeError::kBadPoseLength:
      return "pose field is not 11 bytes";
    case DecodeError::kBadRotation:
      return "rotation is not a unit quaternion";
    case DecodeError::kOutOfRange:
      return "value out of range";
    case DecodeError::kMissingField:
      return "required field missing";
    case DecodeError::kDuplicateField:
      return "field repeated";
    case DecodeError::kUnknownSchema:
      return "unknown schema";
    case DecodeError::kBadPosePadding:
      return "pose bits 86-87 (padding) are not zero";
  }
  return "unknown error";
}

std::uint16_t QuantizeWeight(float weight) {
  if (!(weight > 0.0f)) return 0;  // Also NaN.
  if (weight >= 1.0f) return 1023;
  return static_cast<std::uint16_t>(std::lround(weight * 1023.0f));
}

float DequantizeWeight(std::uint16_t code) { return static_cast<float>(code) / 1023.0f; }

std::int16_t QuantizePositionMm(float metres) {
  if (!std::isfinite(metres)) return 0;
  float mm = std::clamp(metres * 1000.0f, -32767.0f, 32767.0f);
  return static_cast<std::int16_t>(std::lround(mm));
}

std::size_t EncodeFrame(const Frame& frame, std::span<std::uint8_t> out) {
  std::uint8_t weights[kWeightsBytes] = {};
  for (int i = 0; i < kChannelCount; ++i) {
    PutBits(weights, 10 * static_cast<std::size_t>(i), 10, QuantizeWeight(frame.weights[i]));
  }
  std::uint8_t pose[kPoseBytes];
  PackPose(frame.head, pose);
  float confidence = std::isfinite(frame.confidence) ? std::clamp(frame.confidence, 0.0f, 1.0f) : 0;
  std::uint32_t status = static_cast<std::uint32_t>(std::lround(confidence * 255.0f)) |
                         static_cast<std::uint32_t>(frame.flags & kKnownFlags) << 8;

  // Fields in number order and zero scalars left out, exactly as libprotobuf serialises proto3.
  ByteWriter w(out);
  if (frame.participant_id != 0) {
    Tag(w, kParticipant, kFixed32);
    w.Uint(std::uint32_t{frame.participant_id});
  }
  if (frame.sequence != 0) {
    Tag(w, kSequence, kVarint);
    w.Varint(frame.sequence);
  }
  if (frame.capture_time_us != 0) {
    Tag(w, kCaptureTime, kFixed64);
    w.Uint(std::uint64_t{frame.capture_time_us});
  }
  Tag(w, kWeights, kLengthDelimited);
  LengthDelimited(w, weights);
  Tag(w, kPose, kLengthDelimited);
  LengthDelimited(w, pose);
  if (status != 0) {
    Tag(w, kStatus, kVarint);
    w.Varint(status);
  }
  return w.ok() ? w.size() : 0;
}

DecodeError DecodeFrame(std::span<const std::uint8_t> in, Frame* frame) {
  *frame = Frame{};
  frame->confidence = 0.0f;
  Reader r(in);
  std::uint32_t seen = 0;
  while (!r.done()) {
    std::uint64_t tag = 0;
    if (DecodeError e = r.Varint(&tag); e != DecodeError::kNone) return e;
    std::uint64_t number = tag >> 3;
    auto type = static_cast<std::uint32_t>(tag & 7);
    if (number == 0 || number > 0x1fffffff) return DecodeError::kBadWireType;
    if (number > kSchema) {
      if (DecodeError e = r.Skip(type); e != DecodeError::kNone) return e;
      continue;
    }
    std::uint32_t bit = 1u << number;
    if (seen & bit) return DecodeError::kDuplicateField;
    seen |= bit;
    static constexpr WireType kExpected[] = {kVarint,          kFixed32,         kVarint, kFixed64,
                                             kLengthDelimited, kLengthDelimited, kVarint, kVarint};
    if (type != kExpected[number]) {
      return type == 3 || type == 4 || type > 5 ? DecodeError::kBadWireType
                                                : DecodeError::kWrongWireType;
    }
    std::uint64_t value = 0;
    std::span<const std::uint8_t> bytes;
    DecodeError e = DecodeError::kNone;
    switch (number) {
      case kParticipant:
        e = r.Fixed(4, &value);
        frame->participant_id = static_cast<std::uint32_t>(value);
        break;
      case kSequence:
        e = r.Varint(&value);
        if (e == DecodeError::kNone && value > 0xffffffffu) return DecodeError::kOutOfRange;
        frame->sequence = static_cast<std::uint32_t>(value);
        break;
      case kCaptureTime:
        e = r.Fixed(8, &frame->capture_time_us);
        break;
      case kWeights:
        e = r.Bytes(&bytes);
        if (e != DecodeError::kNone) break;
        if (bytes.size() != kWeightsBytes) return DecodeError::kBadWeightsLength;
        for (int i = 0; i < kChannelCount; ++i) {
          std::uint32_t code = GetBits(bytes.data(), 10 * static_cast<std::size_t>(i), 10);
          if (code > 1023) return DecodeError::kOutOfRange;
          frame->weights[i] = DequantizeWeight(static_cast<std::uint16_t>(code));
        }
        break;
      case kPose:
        e = r.Bytes(&bytes);
        if (e == DecodeError::kNone) e = UnpackPose(bytes, &frame->head);
        break;
      case kStatus:
        e = r.Varint(&value);
        if (e == DecodeError::kNone && value >= kStatusLimit) return DecodeError::kOutOfRange;
        frame->confidence = static_cast<float>(value & 0xff) / 255.0f;
        frame->flags = static_cast<std::uint8_t>(value >> 8);
        break;
      case kSchema:
        e = r.Varint(&value);
        if (e == DecodeError::kNone && value != 0) return DecodeError::kUnknownSchema;
        break;
    }
    if (e != DecodeError::kNone) return e;
  }
  if (!(seen & (1u << kWeights)) || !(seen & (1u << kPose))) return DecodeError::kMissingField;
  return DecodeError::kNone;
}

}  // namespace facecast
