// The sensor readers' hot paths allocate nothing: SerialStrainReader::Receive per line (also on the
// lines it drops) and PoseReceiver per datagram. The counting operator new of tests/support counts
// every allocation in this binary; the sends that feed the readers happen outside the counted
// windows.
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <string>

#include "counting_allocator.h"
#include "facecast/capture/pose/receiver.h"
#include "facecast/capture/strain/serial_board.h"
#include "facecast/capture/strain/serial_line.h"
#include "facecast/capture/strain/serial_reader.h"
#include "facecast/shared/log.h"

namespace facecast::capture {
namespace {

using std::chrono::milliseconds;

TEST(CaptureIoAllocationTest, SerialReceiveAllocatesNothing) {
  // Silence the log lines of the dropped lines (the default sink does not allocate either, but
  // the test output need not show them).
  SetLogLevel(LogLevel::kError);
  auto board = strain::SimulatedSerialBoard::Open({});
  ASSERT_TRUE(board.ok()) << board.message();
  strain::SerialReaderOptions options;
  options.path = (*board)->device_path();
  auto reader = strain::SerialStrainReader::Open(options);
  ASSERT_TRUE(reader.ok()) << reader.message();
  strain::StrainSample sample;
  strain::GaugeVector volts = strain::GaugeVector::Constant(1e-4);
  ASSERT_TRUE((*board)->SendSample(0, volts).ok());
  ASSERT_TRUE((*reader)->Receive(milliseconds(2000), &sample));  // Warm-up.

  long counted = 0;
  int received = 0;
  for (int round = 0; round < 20; ++round) {
    for (int k = 0; k < 10; ++k) {
      ASSERT_TRUE((*board)->SendSample(static_cast<std::uint64_t>(round * 10 + k), volts).ok());
    }
    // Hostile bytes too: garbage, a corrupt checksum, a broken-off line.
    ASSERT_TRUE((*board)->SendRaw("\x01\x02garbage").ok());
    ASSERT_TRUE((*board)->SendRaw("$FCS,1,2,3,4,5,6,7,8,9,10*0000\r\n$FCS,1,2").ok());
    const long before = testing::AllocationCount();
    for (int k = 0; k < 10; ++k) received += (*reader)->Receive(milliseconds(2000), &sample);
    counted += testing::AllocationCount() - before;
  }
  EXPECT_EQ(received, 200);
  EXPECT_GE((*reader)->stats().checksum_failures, 19u);
  EXPECT_EQ(counted, 0);
  SetLogLevel(LogLevel::kInfo);
}

TEST(CaptureIoAllocationTest, PosePollAndReceiveAllocateNothing) {
  SetLogLevel(LogLevel::kError);
  auto receiver = pose::PoseReceiver::Open({});
  ASSERT_TRUE(receiver.ok()) << receiver.message();
  auto sender = pose::PoseSender::Open("127.0.0.1:" + std::to_string((*receiver)->port()));
  ASSERT_TRUE(sender.ok()) << sender.message();
  pose::PoseDatagram pose;
  pose::PoseSample sample;
  ASSERT_TRUE((*sender)->Send(pose).ok());
  ASSERT_TRUE((*receiver)->Receive(milliseconds(1000), &sample));  // Warm-up.
  const std::array<std::uint8_t, 5> junk = {1, 2, 3, 4, 5};
  long counted = 0;
  for (int round = 0; round < 50; ++round) {
    ASSERT_TRUE((*sender)->Send(pose).ok());
    ASSERT_TRUE((*sender)->SendRaw(junk).ok());
    const long before = testing::AllocationCount();
    (*receiver)->Receive(milliseconds(1000), &sample);
    (*receiver)->Poll();
    (*receiver)->Latest(&sample);
    counted += testing::AllocationCount() - before;
  }
  EXPECT_EQ((*receiver)->stats().accepted, 51u);
  EXPECT_EQ(counted, 0);
  SetLogLevel(LogLevel::kInfo);
}

}  // namespace
}  // namespace facecast::capture
