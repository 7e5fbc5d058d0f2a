// The codec sits on the per-packet path: encoding and decoding must not allocate.
#include <gtest/gtest.h>

#include "counting_allocator.h"
#include "facecast/shared/frame_codec.h"

namespace facecast {
namespace {

TEST(NoAllocation, EncodeAndDecodeAllocateNothing) {
  Frame frame;
  frame.participant_id = 5;
  frame.weights.fill(0.5f);
  std::uint8_t buffer[kMaxFramePayloadBytes];
  Frame out;
  std::uint8_t garbage[64];
  for (std::size_t i = 0; i < sizeof garbage; ++i) garbage[i] = static_cast<std::uint8_t>(i * 37);
  long before = facecast::testing::AllocationCount();
  for (int i = 0; i < 1000; ++i) {
    frame.sequence = static_cast<std::uint32_t>(i);
    std::size_t size = EncodeFrame(frame, buffer);
    ASSERT_EQ(DecodeFrame({buffer, size}, &out), DecodeError::kNone);
    DecodeError rejected = DecodeFrame(garbage, &out);
    ASSERT_NE(rejected, DecodeError::kNone);
    (void)ToString(rejected);
  }
  EXPECT_EQ(facecast::testing::AllocationCount() - before, 0);
  // The counter works: a real allocation is seen.
  auto* probe = new int(3);
  EXPECT_GT(facecast::testing::AllocationCount() - before, 0);
  delete probe;
}

}  // namespace
}  // namespace facecast
