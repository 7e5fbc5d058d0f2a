// The client engine on datagrams injected "from the server" (no server needed): every drop is
// counted under its protocol::DropReason, as the server counts its own.
#include "facecast/client/engine.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <string>
#include <vector>

#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"

namespace facecast::client {
namespace {

using protocol::DropReason;
using protocol::PacketType;

class EngineDrops : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(protocol::InitCrypto());
    protocol::TokenRequest r;
    r.server_address = "127.0.0.1:9";  // Nothing is sent: the test never calls Update().
    r.session_name = "drops";
    r.participant_id = 1;
    token_ = *protocol::IssueToken(r, protocol::RandomKey(), protocol::UnixNowSeconds());
  }
  std::uint64_t Count(const Engine& e, DropReason why) const {
    return e.stats().dropped_by_reason[static_cast<std::size_t>(why)];
  }
  std::vector<std::uint8_t> Challenge() const {
    std::vector<std::uint8_t> out(protocol::kMaxDatagramBytes);
    protocol::ChallengeToken c{};
    out.resize(protocol::WriteChallenge(c, protocol::ChallengeNonce{}, protocol::RandomKey(),
                                        protocol::AddressBytes{}, out));
    return out;
  }
  std::vector<std::uint8_t> Encrypted(PacketType type, const protocol::Key& key) const {
    std::vector<std::uint8_t> out(protocol::kMaxDatagramBytes);
    const std::uint8_t plain[2] = {0x08, 0x01};
    out.resize(protocol::WriteEncrypted(type, false, 0, 1, plain, key, out));
    return out;
  }
  protocol::ConnectToken token_;
};

TEST_F(EngineDrops, EachRejectedDatagramIsCountedUnderItsReason) {
  EngineOptions o;
  o.token = token_;
  Engine engine(o);
  ASSERT_TRUE(engine.Open(SteadyNowUs()).ok());
  ASSERT_EQ(engine.state(), State::kConnecting);
  const std::uint64_t now = SteadyNowUs();

  engine.InjectForTest({}, now);
  EXPECT_EQ(Count(engine, DropReason::kTooSmall), 1u);
  const std::uint8_t unknown_type[] = {0x0f, 0, 0};
  engine.InjectForTest(unknown_type, now);
  const std::uint8_t wrong_direction[] = {0x00};  // A ConnectionRequest travels c->s only.
  engine.InjectForTest(wrong_direction, now);
  EXPECT_EQ(Count(engine, DropReason::kBadPrefix), 2u);
  std::vector<std::uint8_t> short_challenge = Challenge();
  short_challenge.pop_back();
  engine.InjectForTest(short_challenge, now);
  EXPECT_EQ(Count(engine, DropReason::kBadSize), 1u);
  // An encrypted packet before the handshake finished, and a Denied under another key.
  engine.InjectForTest(Encrypted(PacketType::kWelcome, protocol::RandomKey()), now);
  EXPECT_EQ(Count(engine, DropReason::kUnexpected), 1u);
  std::vector<std::uint8_t> denied(protocol::kDeniedBytes);
  protocol::PlaintextCodec codec;
  codec.WriteDenied(protocol::DenyReason::kSessionFull, protocol::TokenNonce{},
                    protocol::RandomKey(), denied);
  engine.InjectForTest(denied, now);
  EXPECT_EQ(Count(engine, DropReason::kDecryptFailed), 1u);
  EXPECT_EQ(engine.state(), State::kConnecting);  // None of it moved the handshake on.

  // A well-formed Challenge is taken; a second one is no longer expected.
  engine.InjectForTest(Challenge(), now);
  EXPECT_EQ(engine.state(), State::kChallenged);
  engine.InjectForTest(Challenge(), now);
  EXPECT_EQ(Count(engine, DropReason::kUnexpected), 2u);
  // A Welcome that does not open under this connection's keys.
  engine.InjectForTest(Encrypted(PacketType::kWelcome, protocol::RandomKey()), now);
  EXPECT_EQ(Count(engine, DropReason::kDecryptFailed), 2u);

  std::uint64_t sum = 0;
  for (std::uint64_t n : engine.stats().dropped_by_reason) sum += n;
  EXPECT_EQ(sum, engine.stats().dropped);
  EXPECT_EQ(engine.stats().dropped, 8u);
  EXPECT_EQ(Count(engine, DropReason::kNone), 0u);
}

// The server end of one connection, by hand, on a real loopback socket: what the engine sends
// arrives here, what it answers goes back from here. Lets a test check the documented client
// behaviours (PROTOCOL.md) one by one.
class FakeServer {
 public:
  FakeServer() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~FakeServer() { ::close(fd_); }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  // The next datagram from the engine, or empty after `timeout_ms`.
  std::vector<std::uint8_t> Receive(int timeout_ms = 200) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) != 1) return {};
    std::vector<std::uint8_t> d(protocol::kMaxDatagramBytes);
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t n =
        ::recvfrom(fd_, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&from), &len);
    if (n < 0) return {};
    d.resize(static_cast<std::size_t>(n));
    client_ = from;
    return d;
  }
  void Send(std::span<const std::uint8_t> d) {
    ::sendto(fd_, d.data(), d.size(), 0, reinterpret_cast<const sockaddr*>(&client_),
             sizeof client_);
  }
  // An encrypted s2c packet under the connection's server-to-client key.
  void SendEncrypted(PacketType type, std::span<const std::uint8_t> plain) {
    std::vector<std::uint8_t> d(protocol::kMaxDatagramBytes);
    d.resize(
        protocol::WriteEncrypted(type, false, 0, sequence_++, plain, keys.server_to_client, d));
    Send(d);
  }
  void SendControl(std::uint16_t first_id, std::vector<protocol::RosterMessage> messages) {
    std::array<std::uint8_t, protocol::kMaxControlBytes> plain{};
    SendEncrypted(PacketType::kControl,
                  std::span(plain.data(), codec.WriteControl(first_id, messages, plain)));
  }
  void SendDisconnect(protocol::DisconnectReason reason) {
    std::array<std::uint8_t, protocol::kMaxDisconnectBytes> plain{};
    SendEncrypted(PacketType::kDisconnect,
                  std::span(plain.data(), codec.WriteDisconnect(reason, plain)));
  }
  const sockaddr_in& client() const { return client_; }

  protocol::ConnectionKeys keys;
  protocol::PlaintextCodec codec;

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
  sockaddr_in client_{};
  std::uint64_t sequence_ = 1;
};

class EngineBehaviour : public EngineDrops {
 protected:
  // Lets the engine read what the fake server sent (loopback delivers at once; poll to be sure).
  static void Pump(Engine& e, std::uint64_t now) {
    pollfd p{e.fd(), POLLIN, 0};
    ::poll(&p, 1, 100);
    e.Update(now);
  }
  // Runs the handshake against `server`: request, challenge, Welcome (slot 0 of 4).
  void Connect(Engine& engine, FakeServer& server, std::uint64_t now) {
    engine.Update(now);
    const std::vector<std::uint8_t> request = server.Receive();
    protocol::ConnectionRequest r;
    ASSERT_TRUE(protocol::Ok(protocol::ReadConnectionRequest(request, &r)));
    protocol::ChallengeNonce nonce;
    protocol::RandomBytes(nonce);
    std::vector<std::uint8_t> challenge(protocol::kChallengeBytes);
    protocol::WriteChallenge(protocol::ChallengeToken{}, nonce, protocol::RandomKey(),
                             protocol::AddressBytes{}, challenge);
    server.Send(challenge);
    Pump(engine, now);
    ASSERT_EQ(engine.state(), State::kChallenged);
    server.keys = protocol::DeriveConnectionKeys(token_.client_to_server_key,
                                                 token_.server_to_client_key, r.client_salt, nonce);
    std::array<std::uint8_t, protocol::kMaxWelcomeBytes> plain{};
    const std::size_t n = server.codec.WriteWelcome({3, 0, 4, 5000, 250, now}, plain);
    server.SendEncrypted(PacketType::kWelcome, std::span(plain.data(), n));
    Pump(engine, now);
    ASSERT_EQ(engine.state(), State::kConnected);
    Event e;
    while (engine.PollEvent(&e)) {
    }
  }
  EngineOptions Options(const FakeServer& server) const {
    EngineOptions o;
    o.token = token_;
    o.server_override = server.address();
    return o;
  }
  static int Joins(Engine& engine) {
    int joins = 0;
    for (Event e; engine.PollEvent(&e);) joins += e.kind == Event::kJoined;
    return joins;
  }
};

// Control ids start at 0 on every connection; an entry is applied only when its id is the next one
// expected: ids below it (already applied) and entries after a gap are ignored, and the ack
// (ClientKeepalive.next_control_id) names the next id expected.
TEST_F(EngineBehaviour, ControlIdsStartAtZeroAndOnlyTheNextIdIsApplied) {
  FakeServer server;
  Engine engine(Options(server));
  std::uint64_t now = SteadyNowUs();
  ASSERT_TRUE(engine.Open(now).ok());
  ASSERT_NO_FATAL_FAILURE(Connect(engine, server, now));
  while (!server.Receive(50).empty()) {
  }
  using protocol::RosterKind;
  const protocol::RosterMessage join1{RosterKind::kJoin, 1, protocol::Role::kPublish, 9};
  const protocol::RosterMessage join2{RosterKind::kJoin, 2, protocol::Role::kPublish, 10};
  const protocol::RosterMessage leave1{RosterKind::kLeave, 1, protocol::Role::kPublish, 9};
  server.SendControl(1, {join2});  // A gap: id 0 has not arrived.
  Pump(engine, now);
  EXPECT_EQ(Joins(engine), 0);
  server.SendControl(0, {join1, join2});
  Pump(engine, now);
  EXPECT_EQ(Joins(engine), 2);
  server.SendControl(0, {join1});  // Below the next expected id (2): a resend, ignored.
  server.SendControl(2, {leave1});
  Pump(engine, now);
  std::vector<Member> roster;
  engine.Roster(&roster);
  ASSERT_EQ(roster.size(), 1u);
  EXPECT_EQ(roster[0].participant_id, 10u);
  // The engine acks every Control packet at once; the last ack names id 3.
  std::uint16_t last_ack = 0;
  int acks = 0;
  for (std::vector<std::uint8_t> d = server.Receive(); !d.empty(); d = server.Receive(50)) {
    protocol::Header h;
    ASSERT_TRUE(protocol::Ok(protocol::ReadHeader(d, true, &h)));
    std::vector<std::uint8_t> plain(d.size());
    const int n = protocol::OpenEncrypted(d, h, server.keys.client_to_server, plain);
    ASSERT_GE(n, 0);
    protocol::ClientKeepalive k;
    if (h.type != PacketType::kKeepalive) continue;
    ASSERT_TRUE(protocol::Ok(server.codec.ReadClientKeepalive(
        std::span(plain.data(), static_cast<std::size_t>(n)), &k)));
    last_ack = k.next_control_id;
    ++acks;
  }
  EXPECT_EQ(acks, 4);
  EXPECT_EQ(last_ack, 3);
}

// A frame whose source slot has no roster entry is dropped (counted as unexpected); once the join
// arrived the same frame is taken.
TEST_F(EngineBehaviour, AFrameFromASlotWithNoRosterEntryIsDropped) {
  FakeServer server;
  Engine engine(Options(server));
  const std::uint64_t now = SteadyNowUs();
  ASSERT_TRUE(engine.Open(now).ok());
  ASSERT_NO_FATAL_FAILURE(Connect(engine, server, now));
  std::array<std::uint8_t, 1 + kMaxFramePayloadBytes> frame{};
  frame[0] = 2;  // Source slot 2.
  Frame f;
  f.participant_id = 10;
  const std::size_t n = 1 + EncodeFrame(f, std::span(frame).subspan(1));
  server.SendEncrypted(PacketType::kFrame, std::span(frame.data(), n));
  Pump(engine, now);
  EXPECT_EQ(engine.stats().frames_received, 0u);
  EXPECT_EQ(Count(engine, DropReason::kUnexpected), 1u);
  server.SendControl(0, {{protocol::RosterKind::kJoin, 2, protocol::Role::kPublish, 10}});
  server.SendEncrypted(PacketType::kFrame, std::span(frame.data(), n));
  Pump(engine, now);
  EXPECT_EQ(engine.stats().frames_received, 1u);
}

// Disconnect(4 replaced): the client stops (kClosed) and sends nothing more; any other reason
// (here 2, server stopping) makes it connect again after reconnect_delay_ms.
TEST_F(EngineBehaviour, ReplacedStopsReconnectingOtherReasonsDoNot) {
  for (const auto reason :
       {protocol::DisconnectReason::kReplaced, protocol::DisconnectReason::kServerStopping}) {
    FakeServer server;
    Engine engine(Options(server));
    std::uint64_t now = SteadyNowUs();
    ASSERT_TRUE(engine.Open(now).ok());
    ASSERT_NO_FATAL_FAILURE(Connect(engine, server, now));
    while (!server.Receive(50).empty()) {
    }
    server.SendDisconnect(reason);
    Pump(engine, now);
    const bool replaced = reason == protocol::DisconnectReason::kReplaced;
    EXPECT_EQ(engine.state(), replaced ? State::kClosed : State::kWaiting);
    Event e;
    ASSERT_TRUE(engine.PollEvent(&e));
    EXPECT_EQ(e.kind, Event::kDisconnected);
    EXPECT_EQ(e.reason, reason);
    now += 2'000'000;  // Well past the 250 ms reconnect delay.
    engine.Update(now);
    engine.Update(now + 1000);
    std::vector<std::uint8_t> next = server.Receive(100);
    if (replaced) {
      EXPECT_TRUE(next.empty()) << "a replaced client sent a " << next.size() << "-byte datagram";
    } else {
      EXPECT_EQ(next.size(), protocol::kConnectionRequestBytes);
    }
  }
}

// The engine's socket is connect()ed to the server's address: the kernel drops datagrams from any
// other address before the engine sees them.
TEST_F(EngineBehaviour, DatagramsFromAnotherAddressNeverReachTheEngine) {
  FakeServer server;
  Engine engine(Options(server));
  const std::uint64_t now = SteadyNowUs();
  ASSERT_TRUE(engine.Open(now).ok());
  ASSERT_NO_FATAL_FAILURE(Connect(engine, server, now));
  const std::uint64_t in_before = engine.stats().packets_in;
  FakeServer stranger;  // Another port: it speaks to the engine's own address.
  std::array<std::uint8_t, protocol::kMaxDisconnectBytes> plain{};
  const std::size_t pn =
      server.codec.WriteDisconnect(protocol::DisconnectReason::kServerStopping, plain);
  std::vector<std::uint8_t> d(protocol::kMaxDatagramBytes);
  d.resize(protocol::WriteEncrypted(PacketType::kDisconnect, false, 0, 1000,
                                    std::span(plain.data(), pn), server.keys.server_to_client, d));
  const sockaddr_in to = server.client();
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_EQ(::sendto(fd, d.data(), d.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to),
            static_cast<ssize_t>(d.size()));
  ::close(fd);
  Pump(engine, now);
  EXPECT_EQ(engine.stats().packets_in, in_before);
  EXPECT_EQ(engine.state(), State::kConnected);
}

// The handshake timeout (3 s) runs from the first ConnectionRequest of an attempt: a Challenge
// does not restart it.
TEST_F(EngineBehaviour, TheHandshakeTimerDoesNotRestartOnAChallenge) {
  FakeServer server;
  Engine engine(Options(server));
  const std::uint64_t t0 = SteadyNowUs();
  ASSERT_TRUE(engine.Open(t0).ok());
  engine.Update(t0);
  ASSERT_EQ(server.Receive().size(), protocol::kConnectionRequestBytes);
  std::vector<std::uint8_t> challenge(protocol::kChallengeBytes);
  protocol::WriteChallenge(protocol::ChallengeToken{}, protocol::ChallengeNonce{},
                           protocol::RandomKey(), protocol::AddressBytes{}, challenge);
  server.Send(challenge);
  Pump(engine, t0 + 2'500'000);
  ASSERT_EQ(engine.state(), State::kChallenged);
  engine.Update(t0 + 2'900'000);
  EXPECT_EQ(engine.state(), State::kChallenged);
  engine.Update(t0 + 3'100'000);  // 0.6 s after the Challenge, 3.1 s after the attempt began.
  EXPECT_EQ(engine.state(), State::kWaiting);
}

// The server address forms PROTOCOL.md allows in a token: IPv4, localhost, IPv6 in brackets; no
// other host names.
TEST_F(EngineDrops, ServerAddressFormsAreTheDocumentedOnes) {
  for (const char* address : {"127.0.0.1:9", "localhost:9"}) {
    EngineOptions o;
    o.token = token_;
    o.server_override = address;
    Engine engine(o);
    EXPECT_TRUE(engine.Open(SteadyNowUs()).ok()) << address;
  }
  for (const char* address : {"example.com:9", "127.0.0.1", "127.0.0.1:0", "[::1:9"}) {
    EngineOptions o;
    o.token = token_;
    o.server_override = address;
    Engine engine(o);
    const Status s = engine.Open(SteadyNowUs());
    EXPECT_FALSE(s.ok()) << address;
    // shared/endpoint.h's one rule, with the input quoted.
    EXPECT_NE(s.message().find("server address: expected"), std::string::npos) << s.message();
    EXPECT_NE(s.message().find(std::string("'") + address + "'"), std::string::npos) << s.message();
  }
  EngineOptions o;
  o.token = token_;
  o.server_override = "[::1]:9";
  Engine engine(o);
  const Status s = engine.Open(SteadyNowUs());
  if (!s.ok() && s.message().find("expected IP:PORT") == std::string::npos)
    GTEST_SKIP() << "no IPv6 loopback here: " << s.message();
  EXPECT_TRUE(s.ok()) << s.message();
}

}  // namespace
}  // namespace facecast::client
