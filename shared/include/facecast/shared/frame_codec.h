// The compact wire form of a Frame: a protobuf `facecast.wire.FramePayload`
// (shared/proto/frame.proto) with quantised weights and pose, encoded and decoded here without
// allocation and with every read bounds-checked. shared/PROTOCOL.md documents it to the byte, with
// test vectors.
//
// Quantisation: weights 10 bits each (error <= 1/2046), position 1 mm steps within +-32.767 m
// (error
// <= 0.5 mm), rotation smallest-three at 12 bits per component (worst error about 0.075 degrees).
//
// Thread-safety: free functions on caller-owned data; safe from any thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "facecast/shared/frame.h"

namespace facecast {

// The largest encoded FramePayload for any Frame (every field at its largest): 5 + 6 + 9 + 37 + 13
// + 3. A data packet adds at most 23 bytes (header and AEAD tag), so a frame datagram is <= 96
// bytes.
inline constexpr std::size_t kMaxFramePayloadBytes = 73;

enum class DecodeError : std::uint8_t {
  kNone = 0,
  kTruncated,         // Input ended inside a field.
  kBadVarint,         // A varint longer than 10 bytes or overflowing 64 bits.
  kBadWireType,       // A wire type that protobuf does not define (3, 4, 6, 7) or a field number 0.
  kWrongWireType,     // A known field with the wrong wire type.
  kBadWeightsLength,  // The weights field is not exactly 35 bytes.
  kBadPoseLength,     // The pose field is not exactly 11 bytes.
  kBadRotation,       // The smallest-three rotation does not form a unit quaternion.
  kOutOfRange,        // A value outside its field's range (e.g. participant id over 32 bits).
  kMissingField,      // A required field (weights) is absent.
  kDuplicateField,    // A non-repeated field appears twice.
  kUnknownSchema,     // The frame is of a schema this build does not know.
  kBadPosePadding,    // Pose bits 86-87 (padding) are not zero.
};

std::string_view ToString(DecodeError error);

// Writes the payload of `frame` into `out` and returns its size, or 0 if `out` is too small (give
// it kMaxFramePayloadBytes). Values outside their range are clamped (weights to [0,1], position to
// +-32.767 m); the rotation is normalised first.
std::size_t EncodeFrame(const Frame& frame, std::span<std::uint8_t> out);

// Decodes a payload into `frame` or says why not; `frame` is unspecified on error. Unknown fields
// are skipped (forward compatibility). Never reads outside `in`.
DecodeError DecodeFrame(std::span<const std::uint8_t> in, Frame* frame);

// The quantisers, exposed so tests and other engines can check their bounds.
std::uint16_t QuantizeWeight(float weight);     // round(clamp(w,0,1) * 1023)
float DequantizeWeight(std::uint16_t code);     // code / 1023
std::int16_t QuantizePositionMm(float metres);  // round(clamp(m) * 1000)

}  // namespace facecast
