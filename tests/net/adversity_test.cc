// Integration tests under adversity, on loopback with real sockets: 20% loss, duplication and
// reordering through a userspace UDP proxy; forged tokens, replayed packets and floods.
#include <cstring>

#include "facecast/protocol/wire.h"
#include "net_test_util.h"

namespace facecast::testing {
namespace {

using client::Client;
using client::Event;
using protocol::DropReason;
using protocol::Role;

class Adversity : public ServerFixture {};

// Both publisher and receiver sit behind their own lossy proxy (20% loss, 20% duplicates, 0-30 ms
// delay = reordering, both directions). The receiver's samples must follow the sender's signal
// continuously: interpolated (not held or faded) nearly always, and close to the true value at the
// sampled time.
TEST_F(Adversity, TwentyPercentLossReorderDuplicationStreamStaysContinuous) {
  LossyProxy proxy_a(server_->port(), 0.2, 0.2, 30, 4242);
  LossyProxy proxy_b(server_->port(), 0.2, 0.2, 30, 4343);
  auto a = Connect(Token("room", 1), proxy_a.address());
  auto b = Connect(Token("room", 2), proxy_b.address());
  ASSERT_TRUE(WaitFor([&] { return b->Roster().size() == 1 && a->Roster().size() == 1; }, 8000));
  Publisher pub(a.get(), 1, 100);
  ASSERT_TRUE(WaitFor([&] { return b->stats().frames_received > 100; }, 5000));
  int samples = 0, interpolated = 0, faded = 0, on_a_slope = 0;
  double max_error = 0, sum_error = 0, max_error_on_a_slope = 0;
  const std::uint64_t end = NowUs() + 2'500'000;
  while (NowUs() < end) {
    Frame f;
    client::SampleState s;
    ASSERT_TRUE(b->Sample(1, NowUs(), &f, &s));
    ++samples;
    faded += s == client::SampleState::kFading || s == client::SampleState::kNeutral;
    if (s == client::SampleState::kInterpolated) {
      ++interpolated;
      // The sender's capture time travels in head.position_m[0] (ms since the test began), so the
      // check does not depend on the clock mapping.
      const double t_ms =
          (f.head.position_m[0] + 15.0) * 1000.0 + static_cast<double>(TestEpochUs()) / 1000.0;
      const double err = std::abs(f.weights[1] - Publisher::RampMs(t_ms));
      max_error = std::max(max_error, err);
      sum_error += err;
      // Linear interpolation is exact on the wave's straight parts, whatever was lost: only a
      // corner between the two bracketing frames cuts the tip, by slope x gap / 2 (0.01 per lost
      // 10 ms frame, so a run of lost frames at a corner is legitimately large). Frames more than
      // the 150 ms hold apart fade instead, so a sample 150 ms from every corner is on a slope.
      const double from_corner = std::abs(std::fmod(t_ms + 250.0, 500.0) - 250.0);
      if (from_corner > 150.0) {
        ++on_a_slope;
        max_error_on_a_slope = std::max(max_error_on_a_slope, err);
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(11));
  }
  pub.Stop();
  std::printf(
      "samples %d interpolated %d faded %d mean error %.4f max error %.4f (%.4f over %d samples "
      "on a slope) delay over lossy link\n",
      samples, interpolated, faded, sum_error / std::max(1, interpolated), max_error,
      max_error_on_a_slope, on_a_slope);
  EXPECT_GT(samples, 100);
  // Continuous: never faded (no gap beyond the 150 ms hold), mostly between two frames. (Alone on
  // this machine nearly all samples interpolate; the margin is for the stalls of a loaded one, e.g.
  // the flood test running beside it, which hold the last frame for a moment.)
  EXPECT_GE(interpolated, samples * 60 / 100);
  EXPECT_LE(faded, samples / 50);
  EXPECT_LT(sum_error / interpolated, 0.01);
  // On a slope only the quantisation remains: 10-bit weights and capture times carried at the
  // position's 1 mm = 1 ms (0.002 seen). At a corner the hold bounds the cut: 0.002 / ms x 150 / 2.
  EXPECT_GT(on_a_slope, samples / 5);
  EXPECT_LT(max_error_on_a_slope, 0.005);
  EXPECT_LT(max_error, 0.15);
  // Both clocks are this machine's steady clock: the true offset is 0. A sample's error is half
  // the difference of its two one-way delays, so at most half its round trip, exactly (the server
  // stamps between the ping's send and the pong's receipt): that bounds the estimate whatever the
  // load. And the estimate is the sample with the smallest round trip of the last 16 (one per
  // 100 ms keepalive that survives both proxies): through two 0-30 ms delays a round trip is under
  // 30 ms half the time, so the smallest of 16 is over it once in 65 000. Measured in 6 runs at
  // load 14: offsets 0.5-5.0 ms from round trips of 4.3-15.5 ms. (This was |offset| < 15 ms, half
  // the delay spread: the worst error of any one sample through the proxies, which passes a
  // sample picked at random, and fails a good estimate that a stalled machine delays further.)
  for (const Client* c : {a.get(), b.get()}) {
    const client::ClockEstimate clock = c->clock();
    std::printf("clock offset estimate: %lld us from a round trip of %lld us (%d samples)\n",
                static_cast<long long>(clock.offset_us), static_cast<long long>(clock.rtt_us),
                clock.samples);
    EXPECT_EQ(clock.samples, 16);
    EXPECT_LE(std::abs(clock.offset_us), clock.rtt_us / 2 + 1);
    EXPECT_LT(clock.rtt_us, 30'000);
  }
  // Loss really happened: b got clearly fewer frames than were sent... and duplicates were
  // rejected.
  const auto received = b->stats().frames_received;
  EXPECT_LT(received, pub.sent());
  EXPECT_GT(received, pub.sent() / 2);
  EXPECT_GT(server_->drops(DropReason::kReplayed), 0u);  // The duplicates the proxies made.
}

// Roster updates travel on the acked control channel: through 50% loss each way they still arrive,
// in order, and the server had to retransmit.
TEST_F(Adversity, ControlChannelRetransmitsUntilAcked) {
  LossyProxy proxy(server_->port(), 0.0, 0.0, 5, 777);
  auto a = Connect(Token("room", 1), proxy.address());
  ASSERT_TRUE(WaitFor([&] { return a->state() == client::State::kConnected; }, 10000));
  // Cut a off completely while five others join, then let 50% through each way: only
  // retransmission can bring the roster messages sent during the cut.
  proxy.set_loss(1.0);
  std::vector<std::unique_ptr<Client>> others;
  for (std::uint32_t id = 2; id <= 6; ++id) others.push_back(Connect(Token("room", id)));
  ASSERT_TRUE(WaitFor([&] { return others.back()->Roster().size() == 5; }, 5000));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_TRUE(a->Roster().empty());
  proxy.set_loss(0.5);
  std::vector<Event> log;
  ASSERT_TRUE(WaitFor(
      [&] {
        Drain(*a, &log);
        return a->Roster().size() == 5;
      },
      10000));
  others[1]->Close();  // id 3 leaves
  ASSERT_TRUE(WaitFor(
      [&] {
        Drain(*a, &log);
        return Has(log, Event::kLeft, 3);
      },
      10000));
  for (std::uint32_t id = 2; id <= 6; ++id) EXPECT_TRUE(Has(log, Event::kJoined, id)) << id;
  // In order: 3 joined before it left, exactly once each.
  int joined3 = 0, left3 = 0;
  for (const Event& e : log) {
    if (e.participant_id != 3) continue;
    if (e.kind == Event::kJoined) {
      EXPECT_EQ(left3, 0);
      ++joined3;
    }
    if (e.kind == Event::kLeft) ++left3;
  }
  EXPECT_EQ(joined3, 1);
  EXPECT_EQ(left3, 1);
  EXPECT_GT(server_->get().counters().control_retransmits.Get(), 0u);
}

// A client cut off for longer than its timeout: the server times it out (the others are told), the
// client notices on its own, reconnects when the link is back, and everyone sees it again.
TEST_F(Adversity, ClientReconnectsByItselfAfterATimeout) {
  LossyProxy proxy(server_->port(), 0.0, 0.0, 0, 99);
  auto a = Connect(MakeToken(key_, server_->address(), "room", 1, Role::kPublish, /*timeout_s=*/1),
                   proxy.address());
  auto b = Connect(Token("room", 2));
  ASSERT_TRUE(WaitFor([&] { return b->Roster().size() == 1 && a->Roster().size() == 1; }, 5000));
  std::vector<Event> log_a, log_b;
  proxy.set_loss(1.0);
  ASSERT_TRUE(WaitFor(
      [&] {
        Drain(*b, &log_b);
        return Has(log_b, Event::kTimedOut, 1);
      },
      5000));
  ASSERT_TRUE(WaitFor(
      [&] {
        Drain(*a, &log_a);
        return Has(log_a, Event::kDisconnected, 1);
      },
      5000));
  proxy.set_loss(0.0);
  ASSERT_TRUE(WaitFor(
      [&] { return a->state() == client::State::kConnected && a->Roster().size() == 1; }, 8000));
  ASSERT_TRUE(WaitFor(
      [&] {
        Drain(*b, &log_b);
        int joins = 0;
        for (const Event& e : log_b) joins += e.kind == Event::kJoined && e.participant_id == 1;
        return joins == 2;
      },
      5000));
  EXPECT_EQ(a->stats().connects, 2u);
  Publisher pub(a.get(), 1, 100);
  Frame f;
  EXPECT_TRUE(WaitFor([&] { return b->Sample(1, NowUs(), &f); }, 3000));
}

TEST_F(Adversity, ForgedTokenGetsNothing) {
  const int fd = BindLoopback();
  const sockaddr_in server = Loopback(server_->port());
  protocol::ConnectToken t = Token("room", 1);
  // Forged: sealed with another key.
  protocol::ConnectToken forged = MakeToken(protocol::RandomKey(), server_->address(), "room", 1);
  // Altered: expiry pushed out (it is in the token's associated data).
  protocol::ConnectionRequest altered{t.expire_unix_s + 3600, t.nonce, t.sealed, {}};
  protocol::ConnectionRequest bad{forged.expire_unix_s, forged.nonce, forged.sealed, {}};
  std::uint8_t buf[protocol::kConnectionRequestBytes];
  for (const auto& r : {bad, altered}) {
    protocol::WriteConnectionRequest(r, buf);
    ::sendto(fd, buf, sizeof buf, 0, reinterpret_cast<const sockaddr*>(&server), sizeof server);
  }
  ASSERT_TRUE(WaitFor([&] { return server_->drops(DropReason::kTokenInvalid) == 2; }, 2000));
  std::uint8_t reply[2048];
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_LT(::recv(fd, reply, sizeof reply, 0), 0);  // Not a single byte back.
  EXPECT_EQ(server_->get().counters().challenges_sent.Get(), 0u);
  // A spoofed challenge response (random bytes where the sealed challenge goes) opens nothing.
  std::uint8_t response[protocol::kChallengeResponseBytes];
  protocol::RandomBytes(response);
  response[0] = static_cast<std::uint8_t>(protocol::PacketType::kChallengeResponse);
  ::sendto(fd, response, sizeof response, 0, reinterpret_cast<const sockaddr*>(&server),
           sizeof server);
  ASSERT_TRUE(WaitFor([&] { return server_->drops(DropReason::kChallengeInvalid) == 1; }, 2000));
  EXPECT_EQ(server_->get().counters().participants.Get(), 0u);
  ::close(fd);
}

// A legitimate pair keeps talking while (1) every datagram the publisher sent is replayed from
// another socket and (2) one source floods the server with garbage and connection requests.
TEST_F(Adversity, ReplayAndFloodAreRejectedWhileTheSessionContinues) {
  LossyProxy tap(server_->port(), 0.0, 0.0, 0, 1);  // A lossless tap that records a's datagrams.
  auto a = Connect(Token("room", 1), tap.address());
  auto b = Connect(Token("room", 2));
  ASSERT_TRUE(WaitFor([&] { return b->Roster().size() == 1; }, 5000));
  Publisher pub(a.get(), 1, 100);
  ASSERT_TRUE(WaitFor([&] { return b->stats().frames_received > 50; }, 3000));

  // (1) Replay everything recorded so far, from the attacker's own socket and from the tap itself.
  const auto recorded = tap.Recorded();
  const int attacker = BindLoopback();
  const sockaddr_in server = Loopback(server_->port());
  const std::uint64_t relayed_before = server_->get().counters().frames_relayed.Get();
  const std::uint64_t sent_before = pub.sent();
  for (const auto& d : recorded) {
    ::sendto(attacker, d.data(), d.size(), 0, reinterpret_cast<const sockaddr*>(&server),
             sizeof server);
  }
  std::printf("replaying %zu datagrams\n", recorded.size());
  // All but the connection request (answered with a challenge bound to the attacker's address,
  // which nobody answers) and the challenge response (which does not open from another address).
  const bool replayed =
      WaitFor([&] { return server_->drops(DropReason::kReplayed) >= recorded.size() - 2; }, 3000);
  for (int r = 1; r < protocol::kDropReasonCount; ++r) {
    std::printf("drop %s = %llu\n", protocol::ToString(static_cast<DropReason>(r)),
                static_cast<unsigned long long>(server_->drops(static_cast<DropReason>(r))));
  }
  ASSERT_TRUE(replayed);
  // Replays moved nothing: relayed frames grew only by what a published meanwhile.
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_LE(server_->get().counters().frames_relayed.Get() - relayed_before,
            pub.sent() - sent_before + 5);
  EXPECT_EQ(server_->get().counters().address_changes.Get(), 0u);  // Nobody was redirected.

  // (2) Flood: 30000 datagrams from one source as fast as it can: garbage, oversized, truncated,
  // connection requests with the legitimate token (replayed) and frames for a's connection id.
  const std::uint64_t received_before = b->stats().frames_received;
  const std::uint64_t t0 = NowUs();
  std::uint8_t junk[1500];
  for (int i = 0; i < 30000; ++i) {
    protocol::RandomBytes(std::span(junk, 64));
    std::size_t n = 1 + static_cast<std::size_t>(junk[0]) % 200;
    switch (i % 4) {
      case 0:
        break;  // Garbage.
      case 1:
        n = 1400;
        break;  // Oversized.
      case 2:
        std::memcpy(junk, recorded.front().data(), recorded.front().size());
        n = recorded.front().size();
        break;
      case 3:
        junk[0] = 0x15;
        junk[1] = 0;
        junk[2] = 0;
        n = 60;
        break;  // A frame for connection 0.
    }
    ::sendto(attacker, junk, n, 0, reinterpret_cast<const sockaddr*>(&server), sizeof server);
  }
  const double flood_s = static_cast<double>(NowUs() - t0) / 1e6;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const double window_s = static_cast<double>(NowUs() - t0) / 1e6;
  const std::uint64_t during = b->stats().frames_received - received_before;
  std::printf("flood of 30000 datagrams took %.3f s; b received %llu frames in %.3f s (~%.0f/s)\n",
              flood_s, static_cast<unsigned long long>(during), window_s, during / window_s);
  // The publisher runs at 100 Hz (sleep-paced, so a little less); b must keep at least half of it.
  EXPECT_GT(during / window_s, 50.0);
  const auto& c = server_->get().counters();
  EXPECT_GT(c.drops[static_cast<int>(DropReason::kRateLimited)].Get(), 0u);
  EXPECT_EQ(c.participants.Get(), 2u);
  EXPECT_EQ(a->state(), client::State::kConnected);
  EXPECT_EQ(b->state(), client::State::kConnected);
  // The replayed connection requests got challenges only as the handshake bucket allowed (burst 40,
  // 20/s; plus the two real handshakes), each smaller than the request.
  EXPECT_LE(static_cast<double>(c.challenges_sent.Get()), 40 + 20 * window_s + 2 + 1);
  EXPECT_GT(c.drops[static_cast<int>(DropReason::kRateLimited)].Get(), 7000u);
  ::close(attacker);
}

}  // namespace
}  // namespace facecast::testing
