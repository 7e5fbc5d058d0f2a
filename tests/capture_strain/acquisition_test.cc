// Strain acquisition over real UDP sockets on loopback.
#include "facecast/capture/strain/acquisition.h"

#include <gtest/gtest.h>

#include <vector>

namespace facecast::capture::strain {
namespace {

struct Link {
  std::unique_ptr<StrainReceiver> receiver;
  std::unique_ptr<StrainSender> sender;
};

Link Open() {
  auto receiver = StrainReceiver::Open({});
  EXPECT_TRUE(receiver.ok()) << receiver.message();
  auto sender = StrainSender::Open("127.0.0.1:" + std::to_string((*receiver)->port()), {});
  EXPECT_TRUE(sender.ok()) << sender.message();
  return {std::move(receiver).value(), std::move(sender).value()};
}

GaugeVector Volts(int i) {
  BridgeConfig bridge;
  GaugeVector v;
  for (int g = 0; g < kGaugeCount; ++g) v(g) = CodeToVolts(1000 * i + g, bridge);
  return v;
}

TEST(Acquisition, DeliversSamplesWithArrivalTimes) {
  Link link = Open();
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(link.sender->Send(10000 * i, Volts(i)).ok());
  StrainSample s;
  auto previous = std::chrono::steady_clock::time_point{};
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(link.receiver->Receive(std::chrono::milliseconds(1000), &s)) << i;
    EXPECT_EQ(s.sequence, static_cast<std::uint32_t>(i));
    EXPECT_EQ(s.device_time_us, 10000u * i);
    EXPECT_EQ(s.volts, Volts(i));
    EXPECT_FALSE(s.late);
    EXPECT_GE(s.arrival, previous);
    previous = s.arrival;
  }
  EXPECT_FALSE(link.receiver->Receive(std::chrono::milliseconds(20), &s));
  EXPECT_EQ(link.receiver->stats().delivered, 20u);
  EXPECT_EQ(link.receiver->stats().lost, 0u);
}

TEST(Acquisition, CountsLossReorderingDuplicatesAndMalformedDatagrams) {
  Link link = Open();
  // Sequence as sent: 0 1 2 5 4 4 6 9 (3, 7, 8 lost; 4 late; 4 again a duplicate), then junk.
  for (std::uint32_t seq : {0u, 1u, 2u, 5u, 4u, 4u, 6u, 9u}) {
    link.sender->set_next_sequence(seq);
    ASSERT_TRUE(link.sender->Send(seq, Volts(static_cast<int>(seq))).ok());
  }
  const std::vector<std::uint8_t> junk = {1, 2, 3};
  ASSERT_TRUE(link.sender->SendRaw(junk).ok());
  std::vector<std::uint8_t> wrong_magic(kDatagramSize, 0);
  ASSERT_TRUE(link.sender->SendRaw(wrong_magic).ok());
  link.sender->set_next_sequence(10);
  ASSERT_TRUE(link.sender->Send(10, Volts(10)).ok());

  std::vector<std::uint32_t> got;
  std::vector<bool> late;
  StrainSample s;
  while (link.receiver->Receive(std::chrono::milliseconds(200), &s)) {
    got.push_back(s.sequence);
    late.push_back(s.late);
  }
  EXPECT_EQ(got, (std::vector<std::uint32_t>{0, 1, 2, 5, 4, 6, 9, 10}));
  EXPECT_TRUE(late[4]);
  const ReceiverStats& st = link.receiver->stats();
  EXPECT_EQ(st.datagrams, 11u);
  EXPECT_EQ(st.delivered, 8u);
  EXPECT_EQ(st.malformed, 2u);
  EXPECT_EQ(st.duplicates, 1u);
  EXPECT_EQ(st.reordered, 1u);
  EXPECT_EQ(st.lost, 3u);  // 3, 7, 8.
}

TEST(Acquisition, SequenceNumbersWrap) {
  Link link = Open();
  link.sender->set_next_sequence(0xFFFFFFFEu);
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(link.sender->Send(i, Volts(i)).ok());
  StrainSample s;
  int n = 0;
  while (link.receiver->Receive(std::chrono::milliseconds(200), &s)) ++n;
  EXPECT_EQ(n, 4);
  EXPECT_EQ(s.sequence, 1u);
  EXPECT_EQ(link.receiver->stats().lost, 0u);
  EXPECT_EQ(link.receiver->stats().reordered, 0u);
}

TEST(Acquisition, BadEndpointsAreErrors) {
  EXPECT_FALSE(StrainSender::Open("127.0.0.1", {}).ok());
  EXPECT_FALSE(StrainSender::Open("example.org:9000", {}).ok());  // Names are not resolved.
  EXPECT_TRUE(StrainSender::Open("localhost:9000", {}).ok());     // But localhost is 127.0.0.1.
  EXPECT_FALSE(StrainSender::Open("127.0.0.1:0", {}).ok());
  EXPECT_FALSE(StrainSender::Open("127.0.0.1:70000", {}).ok());
  ReceiverOptions options;
  options.address = "not-an-address";
  EXPECT_FALSE(StrainReceiver::Open(options).ok());
}

}  // namespace
}  // namespace facecast::capture::strain
