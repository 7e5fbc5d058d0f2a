// Fuzz target for the frame decoder: any byte string is decoded or rejected, never read out of
// bounds; and whatever decodes re-encodes to a payload that decodes to the same frame.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "facecast/shared/frame_codec.h"

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  facecast::Frame frame;
  frame.participant_id = 9;
  frame.sequence = 1234;
  frame.capture_time_us = 987654321;
  for (int i = 0; i < facecast::kChannelCount; ++i) frame.weights[i] = i / 27.0f;
  frame.head.position_m = {0.1f, 1.6f, -0.3f};
  frame.head.rotation_wxyz = {0.9f, 0.1f, -0.3f, 0.2f};
  frame.flags = facecast::kLowerFaceLost;
  std::vector<std::uint8_t> payload(facecast::kMaxFramePayloadBytes);
  payload.resize(facecast::EncodeFrame(frame, payload));
  return {payload};
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  facecast::Frame frame;
  if (facecast::DecodeFrame({data, size}, &frame) != facecast::DecodeError::kNone) return 0;
  std::uint8_t again[facecast::kMaxFramePayloadBytes];
  std::size_t n = facecast::EncodeFrame(frame, again);
  facecast::Frame round_trip;
  if (n == 0 || facecast::DecodeFrame({again, n}, &round_trip) != facecast::DecodeError::kNone) {
    std::abort();
  }
  // Weights and ids survive exactly; the rotation may move by a quantisation step.
  if (round_trip.participant_id != frame.participant_id || round_trip.sequence != frame.sequence ||
      round_trip.capture_time_us != frame.capture_time_us || round_trip.flags != frame.flags ||
      std::memcmp(round_trip.weights.data(), frame.weights.data(), sizeof frame.weights) != 0 ||
      std::memcmp(round_trip.head.position_m.data(), frame.head.position_m.data(),
                  sizeof frame.head.position_m) != 0) {
    std::abort();
  }
  return 0;
}
