// The relay thread's units (server/src/relay_core.h and the units it composes) without a socket:
// a recording sink takes what they send, the tests pass their own clock, and a client written here
// from the protocol library alone (tokens, handshake packets, packet keys) talks to them. Each
// part is driven on its own where it can be: the control sender on hand-made connections, the
// handshake, the relay path and the timers through RelayCore's entry points.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "counting_allocator.h"
#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"
#include "facecast/shared/log.h"
#include "metrics.h"
#include "relay_core.h"

namespace facecast::server {
namespace {

using protocol::DropReason;
using protocol::PacketType;

// Keeps every datagram the units send, in storage reserved up front (so that tests of the
// allocation-free path can use it too).
class RecordingSink final : public DatagramSink {
 public:
  struct Sent {
    RawAddress to;
    std::size_t size = 0;
    std::array<std::uint8_t, protocol::kMaxDatagramBytes> bytes{};
    std::span<const std::uint8_t> datagram() const { return {bytes.data(), size}; }
  };
  RecordingSink() { sent.reserve(4096); }
  std::span<std::uint8_t> Begin() override { return buffer_; }
  void Commit(const RawAddress& to, std::size_t size) override {
    Sent& s = sent.emplace_back();
    s.to = to;
    s.size = size;
    std::memcpy(s.bytes.data(), buffer_.data(), size);
  }
  void Flush() override { ++flushes; }
  // The datagrams sent to `to`, oldest first.
  std::vector<Sent> To(const RawAddress& to) const {
    std::vector<Sent> out;
    for (const Sent& s : sent)
      if (s.to == to) out.push_back(s);
    return out;
  }

  std::vector<Sent> sent;
  int flushes = 0;

 private:
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> buffer_{};
};

// The timers' view of the rest of the server, recorded.
class FakeLinks final : public TimerLinks {
 public:
  void Total(Counters* out) const override {
    ++totals;
    ClearCounters(out);
    for (const RelayState* s : states) AddCounters(s->counters, out);
  }
  Directory* directory() override { return nullptr; }
  bool has_agones() const override { return agones; }
  void AgonesAlive(std::uint64_t now) override {
    ++alive_calls;
    last_alive_us = now;
  }
  void AgonesLoad(int s, int p) override {
    ++load_calls;
    load_sessions = s;
    load_participants = p;
  }
  bool draining() const override { return drain; }
  std::uint64_t drain_deadline_us() const override { return deadline_us; }
  void StopAll() override { ++stops; }
  void MoveElsewhereOn(int owner, std::uint64_t session) override {
    moved.push_back({owner, session});
  }

  std::vector<const RelayState*> states;
  mutable int totals = 0;
  bool agones = false, drain = false;
  std::uint64_t deadline_us = ~std::uint64_t{0};
  int alive_calls = 0, load_calls = 0, load_sessions = -1, load_participants = -1, stops = 0;
  std::uint64_t last_alive_us = 0;
  std::vector<std::pair<int, std::uint64_t>> moved;
};

// A client of the protocol, from the protocol library only: it builds the handshake packets and
// opens what the server sends it.
struct TestClient {
  TestClient(const protocol::Key& shared_key, const std::string& session, std::uint32_t participant,
             std::uint16_t port, protocol::Role role = protocol::Role::kPublish,
             std::uint32_t timeout_s = 5, std::int64_t issued_ago_s = 0, std::uint64_t ttl_s = 600)
      : address(RawAddress::Loopback4(port)) {
    EXPECT_TRUE(protocol::InitCrypto());
    protocol::TokenRequest r;
    r.server_address = "127.0.0.1:40000";
    r.session_name = session;
    r.participant_id = participant;
    r.role = role;
    r.timeout_s = timeout_s;
    r.ttl_s = ttl_s;
    auto t = protocol::IssueToken(r, shared_key, protocol::UnixNowSeconds() - issued_ago_s);
    EXPECT_TRUE(t.ok()) << t.message();
    token = *t;
    protocol::RandomBytes(salt);
  }
  std::span<const std::uint8_t> Request() {
    protocol::ConnectionRequest q;
    q.expire_unix_s = token.expire_unix_s;
    q.token_nonce = token.nonce;
    q.sealed_token = token.sealed;
    q.client_salt = salt;
    return {out.data(), protocol::WriteConnectionRequest(q, out)};
  }
  // The response to a Challenge datagram (and the keys it gives this connection).
  std::span<const std::uint8_t> Response(std::span<const std::uint8_t> challenge) {
    protocol::ChallengeNonce nonce;
    protocol::SealedChallenge sealed;
    EXPECT_EQ(protocol::ReadChallengeBytes(challenge, PacketType::kChallenge, &nonce, &sealed),
              DropReason::kNone);
    keys = protocol::DeriveConnectionKeys(token.client_to_server_key, token.server_to_client_key,
                                          salt, nonce);
    return {out.data(), protocol::WriteChallengeResponse(nonce, sealed, out)};
  }
  std::span<const std::uint8_t> Encrypted(PacketType type, std::span<const std::uint8_t> plain) {
    return {out.data(), protocol::WriteEncrypted(type, true, connection_id, sequence++, plain,
                                                 keys.client_to_server, out)};
  }
  std::span<const std::uint8_t> Frame(std::span<const std::uint8_t> payload) {
    return Encrypted(PacketType::kFrame, payload);
  }
  std::span<const std::uint8_t> Keepalive(std::uint64_t client_time_us, std::uint16_t ack) {
    std::array<std::uint8_t, 64> plain;
    const std::size_t n = codec.WriteClientKeepalive({client_time_us, ack}, plain);
    return Encrypted(PacketType::kKeepalive, std::span(plain.data(), n));
  }
  std::span<const std::uint8_t> Disconnect() {
    std::array<std::uint8_t, 8> plain;
    const std::size_t n = codec.WriteDisconnect(protocol::DisconnectReason::kClientLeft, plain);
    return Encrypted(PacketType::kDisconnect, std::span(plain.data(), n));
  }
  // Opens a server datagram: its type, and its plaintext in `opened` (-1: it does not open).
  int Open(std::span<const std::uint8_t> d, PacketType* type) {
    protocol::Header h;
    if (protocol::ReadHeader(d, false, &h) != DropReason::kNone) return -1;
    *type = h.type;
    return protocol::OpenEncrypted(d, h, keys.server_to_client, opened);
  }

  RawAddress address;
  protocol::ConnectToken token;
  protocol::Salt salt{};
  protocol::ConnectionKeys keys;
  std::uint16_t connection_id = 0;
  std::uint8_t slot = 0;
  std::uint64_t sequence = 1;
  protocol::PlaintextCodec codec;
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> out{};
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> opened{};  // What Open() opened.
};

constexpr std::uint64_t kT0 = 5'000'000'000;  // The tests' clock starts here (us).

Config SmallConfig() {
  Config c;
  c.max_sessions = 4;
  c.max_participants = 4;
  c.control_queue = 2 * c.max_participants + 2;
  c.stats_interval_s = 0;
  return c;
}

// One relay thread's core (thread `index` of `threads`) with its links recorded.
struct Core {
  explicit Core(const Config& c = SmallConfig(), int threads = 1, int index = 0,
                SessionDirectory* shared_owners = nullptr,
                const HandshakeKeys* shared_keys = nullptr)
      : crypto(protocol::InitCrypto()),
        config(c),
        own_owners(c.max_sessions, threads, (c.max_sessions + threads - 1) / threads),
        owners(shared_owners ? *shared_owners : own_owners),
        keys(shared_keys ? *shared_keys
                         : HandshakeKeys{protocol::RandomKey(), protocol::RandomKey()}),
        core(config, index, threads, (c.max_sessions + threads - 1) / threads, sink,
             RelayLinks{owners, keys, draining,
                        [this](int owner, const Handoff& h) {
                          handoffs.push_back({owner, h});
                        },
                        links}) {
    links.states.push_back(&core.state);
  }

  void Datagram(std::span<const std::uint8_t> d, const RawAddress& from, std::uint64_t now) {
    core.HandleDatagram(d, false, from, now);
    core.EndBatch(now);
  }
  // The last datagram sent to `to`; fails the test when there is none.
  RecordingSink::Sent Last(const RawAddress& to) const {
    const std::vector<RecordingSink::Sent> all = sink.To(to);
    EXPECT_FALSE(all.empty());
    return all.empty() ? RecordingSink::Sent{} : all.back();
  }
  // Handshake of `c` at `now`: request, challenge, response, Welcome (read into c's id and slot).
  void Join(TestClient& c, std::uint64_t now) {
    Datagram(c.Request(), c.address, now);
    const RecordingSink::Sent challenge = Last(c.address);
    ASSERT_EQ(challenge.bytes[0] & 0x0f, static_cast<int>(PacketType::kChallenge));
    sink.sent.clear();
    Datagram(c.Response(challenge.datagram()), c.address, now);
    const std::vector<RecordingSink::Sent> got = sink.To(c.address);
    ASSERT_FALSE(got.empty());
    PacketType type;
    const int n = c.Open(got.front().datagram(), &type);
    ASSERT_GT(n, 0);
    ASSERT_EQ(type, PacketType::kWelcome);
    protocol::Welcome w;
    ASSERT_EQ(c.codec.ReadWelcome(std::span(c.opened.data(), n), &w), DropReason::kNone);
    c.connection_id = w.connection_id;
    c.slot = w.slot;
    sink.sent.clear();
  }
  std::uint64_t drops(DropReason r) const {
    return core.state.counters.drops[static_cast<int>(r)].Get();
  }

  bool crypto;  // libsodium, before anything draws random bytes.
  Config config;
  SessionDirectory own_owners;
  SessionDirectory& owners;
  HandshakeKeys keys;
  std::atomic<bool> draining{false};
  RecordingSink sink;
  FakeLinks links;
  std::vector<std::pair<int, Handoff>> handoffs;
  RelayCore core;
};

// The Control packets among `sent`, opened by `c`.
std::vector<protocol::ControlPacket> ControlsFor(TestClient& c,
                                                 const std::vector<RecordingSink::Sent>& sent,
                                                 int max_slots) {
  std::vector<protocol::ControlPacket> out;
  for (const RecordingSink::Sent& s : sent) {
    PacketType type;
    const int n = c.Open(s.datagram(), &type);
    if (n < 0 || type != PacketType::kControl) continue;
    protocol::ControlPacket p;
    EXPECT_EQ(c.codec.ReadControl(std::span(c.opened.data(), n), max_slots, &p), DropReason::kNone);
    out.push_back(p);
  }
  return out;
}

// Every plaintext of `type` among `sent` that `c` can open.
std::vector<std::vector<std::uint8_t>> Plaintexts(TestClient& c,
                                                  const std::vector<RecordingSink::Sent>& sent,
                                                  PacketType want) {
  std::vector<std::vector<std::uint8_t>> out;
  for (const RecordingSink::Sent& s : sent) {
    PacketType type;
    const int n = c.Open(s.datagram(), &type);
    if (n >= 0 && type == want) out.emplace_back(c.opened.begin(), c.opened.begin() + n);
  }
  return out;
}

std::vector<protocol::DisconnectReason> Disconnects(TestClient& c,
                                                    const std::vector<RecordingSink::Sent>& sent) {
  std::vector<protocol::DisconnectReason> out;
  for (const auto& p : Plaintexts(c, sent, PacketType::kDisconnect)) {
    protocol::DisconnectReason r;
    EXPECT_EQ(c.codec.ReadDisconnect(p, &r), DropReason::kNone);
    out.push_back(r);
  }
  return out;
}

// --- the handshake
// --------------------------------------------------------------------------------

TEST(Handshake, ARequestGetsAChallengeAndItsResponseAWelcomeAndTheRoster) {
  Core s;
  TestClient a(s.keys.shared_key, "standup", 7, 50001, protocol::Role::kPublish, 2);
  s.Datagram(a.Request(), a.address, kT0);
  ASSERT_EQ(s.sink.sent.size(), 1u);
  EXPECT_TRUE(s.sink.sent[0].to == a.address);
  EXPECT_EQ(s.sink.sent[0].bytes[0] & 0x0f, static_cast<int>(PacketType::kChallenge));
  EXPECT_EQ(s.core.state.counters.challenges_sent.Get(), 1u);
  EXPECT_EQ(s.core.state.counters.participants.Get(), 0u);  // A challenge keeps no state.

  const RecordingSink::Sent challenge = s.sink.sent[0];
  s.sink.sent.clear();
  s.Datagram(a.Response(challenge.datagram()), a.address, kT0 + 1000);
  // Welcome, then (at the end of the batch) the roster: a Join of itself.
  ASSERT_EQ(s.sink.sent.size(), 2u);
  PacketType type;
  int n = a.Open(s.sink.sent[0].datagram(), &type);
  ASSERT_GT(n, 0);
  ASSERT_EQ(type, PacketType::kWelcome);
  protocol::Welcome w;
  ASSERT_EQ(a.codec.ReadWelcome(std::span(a.opened.data(), n), &w), DropReason::kNone);
  EXPECT_EQ(w.slot, 0);
  EXPECT_EQ(w.max_participants, 4);
  EXPECT_EQ(w.timeout_ms, 2000u);  // The token's 2 s, below the config's 5 s.
  EXPECT_EQ(w.heartbeat_ms, static_cast<std::uint32_t>(s.config.heartbeat_ms));
  EXPECT_EQ(w.server_time_us, kT0 + 1000);
  // One thread: the wire id is the local index (the last free connection is taken first: 0).
  EXPECT_EQ(w.connection_id, 0);
  const auto controls = ControlsFor(a, s.sink.sent, 4);
  ASSERT_EQ(controls.size(), 1u);
  EXPECT_EQ(controls[0].first_id, 0);
  ASSERT_EQ(controls[0].count, 1);
  EXPECT_EQ(controls[0].messages[0].kind, protocol::RosterKind::kJoin);
  EXPECT_EQ(controls[0].messages[0].participant_id, 7u);
  EXPECT_EQ(s.core.state.counters.connections_accepted.Get(), 1u);
  EXPECT_EQ(s.core.state.counters.participants.Get(), 1u);
  EXPECT_EQ(s.core.state.counters.sessions.Get(), 1u);
  EXPECT_EQ(s.owners.Owner(protocol::SessionIdFromName("standup")), 0);
}

TEST(Handshake, ForgedTokensAndChallengesFromElsewhereAreDroppedUnanswered) {
  Core s;
  TestClient forged(protocol::RandomKey(), "standup", 7, 50001);  // Another issuer's key.
  s.Datagram(forged.Request(), forged.address, kT0);
  EXPECT_TRUE(s.sink.sent.empty());
  EXPECT_EQ(s.drops(DropReason::kTokenInvalid), 1u);

  TestClient a(s.keys.shared_key, "standup", 8, 50002);
  s.Datagram(a.Request(), a.address, kT0);
  ASSERT_EQ(s.sink.sent.size(), 1u);
  const RecordingSink::Sent challenge = s.sink.sent[0];
  s.sink.sent.clear();
  // The challenge is bound to the address it was sent to.
  s.Datagram(a.Response(challenge.datagram()), RawAddress::Loopback4(50003), kT0);
  EXPECT_TRUE(s.sink.sent.empty());
  EXPECT_EQ(s.drops(DropReason::kChallengeInvalid), 1u);
  // And it expires after challenge-ttl-ms.
  const std::uint64_t late = kT0 + std::uint64_t(s.config.challenge_ttl_ms) * 1000 + 1;
  s.Datagram(a.Response(challenge.datagram()), a.address, late);
  EXPECT_TRUE(s.sink.sent.empty());
  EXPECT_EQ(s.drops(DropReason::kChallengeInvalid), 2u);
  EXPECT_EQ(s.core.state.counters.participants.Get(), 0u);
}

TEST(Handshake, ExpiredTokensFullSessionsAndADrainingServerAreDenied) {
  Config c = SmallConfig();
  c.max_participants = 2;
  c.control_queue = 6;
  Core s(c);
  auto denied = [&](TestClient& who) {
    const RecordingSink::Sent d = s.Last(who.address);
    protocol::DenyReason reason{};
    EXPECT_EQ(who.codec.ReadDenied(d.datagram(), who.token.server_to_client_key, &reason),
              DropReason::kNone);
    return reason;
  };
  TestClient old(s.keys.shared_key, "standup", 1, 50001, protocol::Role::kPublish, 5, 700, 600);
  s.Datagram(old.Request(), old.address, kT0);
  EXPECT_EQ(denied(old), protocol::DenyReason::kTokenExpired);

  TestClient a(s.keys.shared_key, "standup", 1, 50002), b(s.keys.shared_key, "standup", 2, 50003);
  s.Join(a, kT0);
  s.Join(b, kT0);
  TestClient third(s.keys.shared_key, "standup", 3, 50004);
  s.Datagram(third.Request(), third.address, kT0);
  EXPECT_EQ(denied(third), protocol::DenyReason::kSessionFull);
  // A member of a full session may still come back (same participant id, same slot).
  TestClient a_again(s.keys.shared_key, "standup", 1, 50005);
  s.Datagram(a_again.Request(), a_again.address, kT0);
  EXPECT_EQ(s.Last(a_again.address).bytes[0] & 0x0f, static_cast<int>(PacketType::kChallenge));

  s.draining = true;
  TestClient other(s.keys.shared_key, "another", 4, 50006);
  s.Datagram(other.Request(), other.address, kT0);
  EXPECT_EQ(denied(other), protocol::DenyReason::kServerFull);
  EXPECT_EQ(s.core.state.counters.denied_sent.Get(), 3u);
}

TEST(Handshake, TheSameParticipantAgainGetsItsSlotWithNewKeysAndTheOldAddressIsToldReplaced) {
  Core s;
  TestClient a(s.keys.shared_key, "standup", 1, 50001), b(s.keys.shared_key, "standup", 2, 50002);
  s.Join(a, kT0);
  s.Join(b, kT0);
  TestClient b2(s.keys.shared_key, "standup", 2, 50003);  // b's client restarted elsewhere.
  s.Datagram(b2.Request(), b2.address, kT0 + 10);
  const RecordingSink::Sent challenge = s.Last(b2.address);
  s.sink.sent.clear();
  s.Datagram(b2.Response(challenge.datagram()), b2.address, kT0 + 20);
  EXPECT_EQ(Disconnects(b, s.sink.To(b.address)),
            std::vector{protocol::DisconnectReason::kReplaced});
  const auto welcomes = Plaintexts(b2, s.sink.To(b2.address), PacketType::kWelcome);
  ASSERT_EQ(welcomes.size(), 1u);
  protocol::Welcome w;
  ASSERT_EQ(b2.codec.ReadWelcome(welcomes[0], &w), DropReason::kNone);
  EXPECT_EQ(w.slot, b.slot);
  EXPECT_EQ(w.connection_id, b.connection_id);
  EXPECT_EQ(s.core.state.counters.connections_replaced.Get(), 1u);
  EXPECT_EQ(s.core.state.counters.participants.Get(), 2u);
  // The old keys no longer open anything sent to the new address.
  EXPECT_TRUE(Plaintexts(b, s.sink.To(b2.address), PacketType::kWelcome).empty());
}

// A participant reconnecting in a loop (a client restarting, or two holders of one token) is
// counted every time but logged at most 5 times per 10 s; the stats line carries the count.
TEST(Handshake, AReconnectLoopIsCountedEveryTimeButLoggedAFewTimes) {
  std::vector<std::string> lines;
  SetLogSink([&lines](LogLevel, std::string_view line) { lines.emplace_back(line); });
  const LogLevel level = GetLogLevel();
  SetLogLevel(LogLevel::kInfo);
  Config c = SmallConfig();
  c.stats_interval_s = 1;
  Core s(c);
  TestClient a(s.keys.shared_key, "standup", 1, 50001);
  s.Join(a, kT0);
  const auto start = std::chrono::steady_clock::now();
  constexpr int kReplacements = 1000;
  std::uint64_t now = kT0;
  for (int i = 0; i < kReplacements; ++i) {
    TestClient again(s.keys.shared_key, "standup", 1, static_cast<std::uint16_t>(50002 + i % 2));
    now += 1'000'000;  // A second apart: the per-source handshake limiter lets each one through.
    s.Join(again, now);
    if (HasFatalFailure()) break;
  }
  const double elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  s.core.timers.Tick(now, false);
  SetLogSink({});
  SetLogLevel(level);

  EXPECT_EQ(s.core.state.counters.connections_replaced.Get(), std::uint64_t{kReplacements});
  EXPECT_EQ(s.core.state.counters.participants.Get(), 1u);
  int logged = 0;
  std::uint64_t reported_suppressed = 0;
  std::string stats;
  for (const std::string& line : lines) {
    if (line.find("participant 1 of session 'standup'") != std::string::npos &&
        line.find("replaced by a new connection (slot 0)") != std::string::npos) {
      ++logged;
      if (const std::size_t at = line.find(" similar lines suppressed"); at != std::string::npos)
        reported_suppressed += std::strtoull(line.c_str() + line.rfind('(', at) + 1, nullptr, 10);
    }
    if (line.rfind("stats: ", 0) == 0) stats = line;
  }
  // 5 per started 10 s window of the loop (one window on an idle machine).
  const int bound = 5 * (1 + static_cast<int>(elapsed_s / 10));
  EXPECT_GE(logged, 1);
  EXPECT_LE(logged, bound) << "in " << elapsed_s << " s";
  EXPECT_LE(static_cast<std::uint64_t>(logged) + reported_suppressed, std::uint64_t{kReplacements});
  std::printf("%d replacements in %.2f s: %d lines logged, %llu reported as suppressed\n",
              kReplacements, elapsed_s, logged,
              static_cast<unsigned long long>(reported_suppressed));
  EXPECT_NE(stats.find(" replaced 1000"), std::string::npos) << stats;
}

TEST(Handshake, ASessionOwnedByAnotherThreadIsHandedToItAndAnsweredThere) {
  ASSERT_TRUE(protocol::InitCrypto());
  const Config c = SmallConfig();
  SessionDirectory owners(c.max_sessions, 2, 2);
  const HandshakeKeys keys{protocol::RandomKey(), protocol::RandomKey()};
  Core t0(c, 2, 0, &owners, &keys), t1(c, 2, 1, &owners, &keys);
  ASSERT_EQ(owners.Place(111), 0);  // Thread 0 has one session: the next goes to thread 1.
  const std::uint64_t id = protocol::SessionIdFromName("standup");
  ASSERT_EQ(owners.Place(id), 1);

  TestClient a(keys.shared_key, "standup", 1, 50001);
  t0.Datagram(a.Request(), a.address, kT0);  // Steered to thread 0 (a new client has no id).
  EXPECT_TRUE(t0.sink.sent.empty());
  ASSERT_EQ(t0.handoffs.size(), 1u);
  EXPECT_EQ(t0.handoffs[0].first, 1);
  EXPECT_EQ(t0.handoffs[0].second.hops, 1);
  t1.core.Receive(t0.handoffs[0].second, kT0);
  ASSERT_EQ(t1.sink.sent.size(), 1u);
  const RecordingSink::Sent challenge = t1.sink.sent[0];
  t1.sink.sent.clear();

  t0.Datagram(a.Response(challenge.datagram()), a.address, kT0 + 5);
  ASSERT_EQ(t0.handoffs.size(), 2u);
  EXPECT_TRUE(t0.handoffs[1].second.response);
  t1.core.Receive(t0.handoffs[1].second, kT0 + 5);
  const auto welcomes = Plaintexts(a, t1.sink.To(a.address), PacketType::kWelcome);
  ASSERT_EQ(welcomes.size(), 1u);
  protocol::Welcome w;
  ASSERT_EQ(a.codec.ReadWelcome(welcomes[0], &w), DropReason::kNone);
  EXPECT_EQ(w.connection_id % 2, 1);  // Thread 1's id: the steering filter sends it there.
  EXPECT_EQ(t1.core.state.counters.participants.Get(), 1u);
  EXPECT_EQ(t0.core.state.counters.participants.Get(), 0u);
}

// --- the relay path
// -------------------------------------------------------------------------------

struct JoinedMembers : ::testing::Test {
  Core s;
  TestClient a{s.keys.shared_key, "standup", 1, 50001};
  TestClient b{s.keys.shared_key, "standup", 2, 50002};
  TestClient viewer{s.keys.shared_key, "standup", 3, 50003, protocol::Role::kSubscribe};
  TestClient stranger{s.keys.shared_key, "elsewhere", 4, 50004};
  void SetUp() override {
    s.Join(a, kT0);
    s.Join(b, kT0);
    s.Join(viewer, kT0);
    s.Join(stranger, kT0);
  }
};

TEST_F(JoinedMembers, AFrameReachesEveryOtherMemberOfItsSessionOnceWithTheSendersSlot) {
  const std::array<std::uint8_t, 5> payload = {9, 8, 7, 6, 5};
  s.Datagram(a.Frame(payload), a.address, kT0 + 100);
  EXPECT_EQ(s.sink.sent.size(), 2u);
  EXPECT_TRUE(s.sink.To(a.address).empty());
  EXPECT_TRUE(s.sink.To(stranger.address).empty());
  for (TestClient* to : {&b, &viewer}) {
    const auto frames = Plaintexts(*to, s.sink.To(to->address), PacketType::kFrame);
    ASSERT_EQ(frames.size(), 1u);
    const std::vector<std::uint8_t> want = {a.slot, 9, 8, 7, 6, 5};
    EXPECT_EQ(frames[0], want);
  }
  EXPECT_EQ(s.core.state.counters.frames_received.Get(), 1u);
  EXPECT_EQ(s.core.state.counters.frames_relayed.Get(), 2u);
  EXPECT_EQ(s.core.relay.TakeRelayedCopies(), 2u);
  EXPECT_EQ(s.core.relay.TakeRelayedCopies(), 0u);
}

TEST_F(JoinedMembers, ReplayedForgedUnknownAndSubscriberFramesAreDroppedByReason) {
  const std::array<std::uint8_t, 3> payload = {1, 2, 3};
  const std::span<const std::uint8_t> f = a.Frame(payload);
  std::vector<std::uint8_t> frame(f.begin(), f.end());
  s.Datagram(frame, a.address, kT0 + 1);
  s.sink.sent.clear();
  s.Datagram(frame, a.address, kT0 + 2);
  EXPECT_EQ(s.drops(DropReason::kReplayed), 1u);
  const std::span<const std::uint8_t> next = a.Frame(payload);
  std::vector<std::uint8_t> tampered(next.begin(), next.end());
  tampered.back() ^= 1;
  s.Datagram(tampered, a.address, kT0 + 3);
  EXPECT_EQ(s.drops(DropReason::kDecryptFailed), 1u);
  a.connection_id = 15;  // Nobody holds it.
  s.Datagram(a.Frame(payload), a.address, kT0 + 4);
  a.connection_id = 0;
  EXPECT_EQ(s.drops(DropReason::kUnknownConnection), 1u);
  s.Datagram(viewer.Frame(payload), viewer.address, kT0 + 5);
  EXPECT_EQ(s.drops(DropReason::kForbidden), 1u);
  EXPECT_TRUE(s.sink.sent.empty());
  EXPECT_EQ(s.core.state.counters.frames_relayed.Get(), 2u);  // The first frame's copies only.
}

TEST_F(JoinedMembers, AKeepaliveAcksTheControlChannelAndIsEchoed) {
  Connection& conn = s.core.state.connections[a.connection_id];
  ASSERT_GT(conn.control.count(), 0);  // The roster it was sent, unacked.
  const std::uint16_t next =
      static_cast<std::uint16_t>(conn.control.first_id() + conn.control.count());
  s.Datagram(a.Keepalive(123456, next), a.address, kT0 + 50);
  EXPECT_EQ(conn.control.count(), 0);
  const auto pongs = Plaintexts(a, s.sink.To(a.address), PacketType::kKeepalive);
  ASSERT_EQ(pongs.size(), 1u);
  protocol::ServerKeepalive k;
  ASSERT_EQ(a.codec.ReadServerKeepalive(pongs[0], &k), DropReason::kNone);
  EXPECT_EQ(k.echoed_client_time_us, 123456u);
  EXPECT_EQ(k.server_time_us, kT0 + 50);
}

TEST_F(JoinedMembers, ADisconnectRemovesTheMemberTellsTheOthersAndTheLastClosesTheSession) {
  s.Datagram(b.Disconnect(), b.address, kT0 + 10);
  EXPECT_EQ(s.core.state.counters.disconnects.Get(), 1u);
  EXPECT_EQ(s.core.state.counters.participants.Get(), 3u);
  for (TestClient* to : {&a, &viewer}) {
    bool told = false;
    for (const auto& p : ControlsFor(*to, s.sink.To(to->address), 4))
      for (int k = 0; k < p.count; ++k)
        told =
            told || (p.messages[static_cast<std::size_t>(k)].kind == protocol::RosterKind::kLeave &&
                     p.messages[static_cast<std::size_t>(k)].participant_id == 2);
    EXPECT_TRUE(told);
  }
  EXPECT_TRUE(s.sink.To(stranger.address).empty());
  const std::uint64_t id = protocol::SessionIdFromName("standup");
  s.Datagram(a.Disconnect(), a.address, kT0 + 11);
  s.Datagram(viewer.Disconnect(), viewer.address, kT0 + 12);
  EXPECT_EQ(s.core.state.counters.sessions.Get(), 1u);  // "elsewhere" is left.
  EXPECT_EQ(s.owners.Owner(id), -1);                    // Its ownership was given up.
}

TEST_F(JoinedMembers, TheNewestAuthenticatedPacketMovesAMemberToItsNewAddress) {
  const std::array<std::uint8_t, 2> payload = {4, 4};
  const RawAddress moved = RawAddress::Loopback4(50100);
  s.Datagram(b.Frame(payload), moved, kT0 + 1);
  EXPECT_EQ(s.core.state.counters.address_changes.Get(), 1u);
  s.sink.sent.clear();
  s.Datagram(a.Frame(payload), a.address, kT0 + 2);
  EXPECT_EQ(Plaintexts(b, s.sink.To(moved), PacketType::kFrame).size(), 1u);
  EXPECT_TRUE(s.sink.To(b.address).empty());
}

TEST_F(JoinedMembers, RelayingAllocatesNothing) {
  const std::array<std::uint8_t, 40> payload{};
  // Warm: the codecs' messages and the sink's storage exist.
  s.Datagram(a.Frame(payload), a.address, kT0 + 1);
  s.Datagram(a.Keepalive(1, 0), a.address, kT0 + 2);
  s.sink.sent.clear();
  const long before = facecast::testing::AllocationCount();
  for (int i = 0; i < 1000; ++i) {  // 200 frames/s: below the member's rate limit.
    const std::uint64_t now = kT0 + 10'000 + 5'000 * static_cast<std::uint64_t>(i);
    s.core.HandleDatagram(a.Frame(payload), false, a.address, now);
    s.core.EndBatch(now);
    s.sink.sent.clear();
  }
  s.core.HandleDatagram(b.Keepalive(2, 0), false, b.address, kT0 + 6'000'000);
  EXPECT_EQ(facecast::testing::AllocationCount() - before, 0);
  EXPECT_EQ(s.core.state.counters.frames_relayed.Get(), 2u + 2000u);
}

// --- the outbox and the members, on connections made by hand
// --------------------------------------

// A connection in use at `port` with fresh server-to-client keys, and a client that reads them.
Connection& HandMade(RelayState& state, int local, std::uint16_t port, TestClient* reader) {
  Connection& m = state.connections[static_cast<std::size_t>(local)];
  m.used = true;
  m.address = RawAddress::Loopback4(port);
  m.keys.server_to_client = protocol::RandomKey();
  m.control.Reset();
  reader->keys.server_to_client = m.keys.server_to_client;
  return m;
}

TEST(Outbox, EachPacketTakesTheMembersNextSequenceAndCopiesAreDistinctPackets) {
  ASSERT_TRUE(protocol::InitCrypto());
  RecordingSink sink;
  RelayState state(SmallConfig(), 0, 1, 1);
  Outbox outbox(sink, state.counters);
  TestClient reader(protocol::RandomKey(), "x", 1, 50001);
  Connection& m = HandMade(state, 1, 50001, &reader);
  outbox.SendDisconnect(m, protocol::DisconnectReason::kReplaced, kT0 + 7, 3);
  outbox.SendKeepalive(m, 99, kT0 + 8);
  ASSERT_EQ(sink.sent.size(), 4u);
  for (std::size_t i = 0; i < sink.sent.size(); ++i) {
    protocol::Header h;
    ASSERT_EQ(protocol::ReadHeader(sink.sent[i].datagram(), false, &h), DropReason::kNone);
    EXPECT_EQ(h.sequence, i + 1);  // Never a nonce twice under one key.
    EXPECT_TRUE(sink.sent[i].to == m.address);
  }
  EXPECT_EQ(Disconnects(reader, sink.sent), std::vector(3, protocol::DisconnectReason::kReplaced));
  EXPECT_EQ(m.send_sequence, 5u);
  EXPECT_EQ(m.last_send_us, kT0 + 8);  // The heartbeat counts from the last send.
  EXPECT_EQ(sink.flushes, 0);          // The caller decides when the batch goes.
  outbox.Flush();
  EXPECT_EQ(sink.flushes, 1);
}

TEST(Outbox, AChallengeOpensOnlyForItsAddressAndDeniedOnlyWithTheTokensKey) {
  ASSERT_TRUE(protocol::InitCrypto());
  RecordingSink sink;
  RelayState state(SmallConfig(), 0, 1, 1);
  Outbox outbox(sink, state.counters);
  const protocol::Key challenge_key = protocol::RandomKey();
  protocol::ChallengeToken ct;
  ct.token.session_id = 42;
  ct.token.participant_id = 5;
  ct.token.session_name = protocol::SessionName::From("standup");  // Layout 2 carries it.
  ct.issued_us = kT0;
  const RawAddress to = RawAddress::Loopback4(50001), other = RawAddress::Loopback4(50002);
  outbox.SendChallenge(ct, challenge_key, to);
  ASSERT_EQ(sink.sent.size(), 1u);
  protocol::ChallengeNonce nonce;
  protocol::SealedChallenge sealed;
  ASSERT_EQ(protocol::ReadChallengeBytes(sink.sent[0].datagram(), PacketType::kChallenge, &nonce,
                                         &sealed),
            DropReason::kNone);
  protocol::ChallengeToken opened;
  ASSERT_EQ(protocol::OpenChallenge(nonce, sealed, challenge_key, to.Bytes(), &opened),
            DropReason::kNone);
  EXPECT_EQ(opened.token.session_id, 42u);
  EXPECT_EQ(opened.token.session_name.view(), "standup");
  EXPECT_EQ(opened.issued_us, kT0);
  EXPECT_EQ(protocol::OpenChallenge(nonce, sealed, challenge_key, other.Bytes(), &opened),
            DropReason::kChallengeInvalid);

  const protocol::Key s2c = protocol::RandomKey();
  outbox.SendDenied(protocol::DenyReason::kSessionFull, s2c, to);
  ASSERT_EQ(sink.sent.size(), 2u);
  protocol::PlaintextCodec codec;
  protocol::DenyReason reason{};
  EXPECT_EQ(codec.ReadDenied(sink.sent[1].datagram(), s2c, &reason), DropReason::kNone);
  EXPECT_EQ(reason, protocol::DenyReason::kSessionFull);
  EXPECT_NE(codec.ReadDenied(sink.sent[1].datagram(), protocol::RandomKey(), &reason),
            DropReason::kNone);
  EXPECT_EQ(state.counters.challenges_sent.Get(), 1u);
  EXPECT_EQ(state.counters.denied_sent.Get(), 1u);
}

TEST(Members, AConnectionTakesTheShorterTimeoutAndLeavingFreesItsSlotAndTheSession) {
  ASSERT_TRUE(protocol::InitCrypto());
  Config c = SmallConfig();
  c.timeout_ms = 3000;
  RecordingSink sink;
  RelayState state(c, 0, 1, 2);
  Outbox outbox(sink, state.counters);
  ControlSender control(state, outbox);
  SessionDirectory owners(c.max_sessions, 1, 2);
  Members members(state, control, owners);
  ASSERT_EQ(owners.Place(42), 0);
  const int si = state.sessions.Open(42);
  protocol::ChallengeToken ct;
  ct.token.session_id = 42;
  ct.token.participant_id = 5;
  ct.token.timeout_s = 10;  // The config's 3 s bound wins.
  ct.token.client_to_server_key = protocol::RandomKey();
  ct.token.server_to_client_key = protocol::RandomKey();
  protocol::RandomBytes(ct.client_salt);
  protocol::ChallengeNonce nonce;
  protocol::RandomBytes(nonce);
  const std::uint16_t ci = state.free_connections.back();
  state.free_connections.pop_back();
  Connection& m = state.connections[ci];
  m.send_sequence = 77;  // Leftovers of a previous member of this connection.
  m.overflowed = true;
  members.InitConnection(m, si, 0, ct, nonce, RawAddress::Loopback4(50001), kT0);
  state.sessions.Join(si, 0, ci, 5);
  EXPECT_TRUE(m.used);
  EXPECT_FALSE(m.overflowed);
  EXPECT_EQ(m.send_sequence, 1u);
  EXPECT_EQ(m.timeout_us, 3'000'000u);
  const protocol::ConnectionKeys want = protocol::DeriveConnectionKeys(
      ct.token.client_to_server_key, ct.token.server_to_client_key, ct.client_salt, nonce);
  EXPECT_EQ(m.keys.server_to_client, want.server_to_client);
  EXPECT_EQ(m.keys.client_to_server, want.client_to_server);

  const std::size_t free_before = state.free_connections.size();
  members.RemoveConnection(m, protocol::RosterKind::kLeave, kT0 + 1);
  EXPECT_FALSE(m.used);
  EXPECT_EQ(state.free_connections.size(), free_before + 1);
  EXPECT_EQ(state.free_connections.back(), ci);
  EXPECT_FALSE(state.sessions.open(si));  // It was the last member.
  EXPECT_EQ(owners.Owner(42), -1);
  EXPECT_EQ(state.counters.participants.Get(), 0u);
}

// --- the control sender, on connections made by hand ---------------------------------------------

TEST(ControlSender, QueuedMessagesLeaveOncePerMemberAtTheEndOfTheBatchAndAFullQueueOverflows) {
  ASSERT_TRUE(protocol::InitCrypto());
  const Config c = SmallConfig();
  RecordingSink sink;
  RelayState state(c, 0, 1, 1);
  Outbox outbox(sink, state.counters);
  ControlSender control(state, outbox);
  TestClient reader(protocol::RandomKey(), "x", 1, 50001);
  Connection& m = HandMade(state, 2, 50001, &reader);
  for (std::uint32_t p = 1; p <= 3; ++p)
    control.QueueControl(m, {protocol::RosterKind::kJoin, static_cast<std::uint8_t>(p - 1),
                             protocol::Role::kPublish, p});
  EXPECT_TRUE(sink.sent.empty());  // Nothing before the end of the batch.
  control.FlushDirty(kT0);
  auto controls = ControlsFor(reader, sink.sent, 4);
  ASSERT_EQ(controls.size(), 1u);  // One packet for three messages.
  EXPECT_EQ(controls[0].first_id, 0);
  ASSERT_EQ(controls[0].count, 3);
  EXPECT_EQ(controls[0].messages[2].participant_id, 3u);
  EXPECT_EQ(m.last_control_send_us, kT0);
  EXPECT_EQ(state.counters.control_sent.Get(), 1u);
  sink.sent.clear();
  control.FlushDirty(kT0 + 1);
  EXPECT_TRUE(sink.sent.empty());  // Not dirty any more; the timers resend.

  control.Ack(m, 2);  // Ids 0 and 1 arrived.
  control.SendControl(m, kT0 + 2);
  controls = ControlsFor(reader, sink.sent, 4);
  ASSERT_EQ(controls.size(), 1u);
  EXPECT_EQ(controls[0].first_id, 2);
  EXPECT_EQ(controls[0].count, 1);

  for (int i = 0; i < m.control.capacity(); ++i)
    control.QueueControl(m, {protocol::RosterKind::kLeave, 0, protocol::Role::kPublish, 9});
  EXPECT_TRUE(m.overflowed);  // It never acks: the timers drop it.
}

// --- the timers
// -----------------------------------------------------------------------------------

TEST_F(JoinedMembers, ASilentMemberTimesOutAndTheOthersAreTold) {
  // Everyone but a keeps talking; a's token timeout is 5 s.
  const std::uint64_t later = kT0 + 5'000'000 + 1;
  for (TestClient* c : {&b, &viewer, &stranger})
    s.Datagram(c->Keepalive(1, 0), c->address, later - 1000);
  s.sink.sent.clear();
  s.core.timers.Tick(later, false);
  EXPECT_EQ(Disconnects(a, s.sink.To(a.address)),
            std::vector{protocol::DisconnectReason::kTimedOut});
  EXPECT_EQ(s.core.state.counters.timeouts.Get(), 1u);
  EXPECT_EQ(s.core.state.counters.participants.Get(), 3u);
  bool told = false;
  for (const auto& p : ControlsFor(b, s.sink.To(b.address), 4))
    for (int k = 0; k < p.count; ++k)
      told =
          told || (p.messages[static_cast<std::size_t>(k)].kind == protocol::RosterKind::kTimeout &&
                   p.messages[static_cast<std::size_t>(k)].participant_id == 1);
  EXPECT_TRUE(told);
  EXPECT_GE(s.sink.flushes, 1);
}

TEST_F(JoinedMembers, UnackedControlIsResentEveryResendIntervalAndSilenceGetsAKeepalive) {
  const std::uint64_t resend = std::uint64_t(s.config.control_resend_ms) * 1000;
  const std::uint64_t heartbeat = std::uint64_t(s.config.heartbeat_ms) * 1000;
  ASSERT_LT(resend, heartbeat);
  s.core.timers.Tick(kT0 + resend - 1, false);
  EXPECT_TRUE(s.sink.sent.empty());
  s.core.timers.Tick(kT0 + resend, false);
  EXPECT_EQ(s.core.state.counters.control_retransmits.Get(), 4u);  // Nobody acked.
  EXPECT_EQ(ControlsFor(a, s.sink.To(a.address), 4).size(), 1u);
  // a acks everything (and is answered); a heartbeat after that answer, only a keepalive goes to
  // it.
  Connection& conn = s.core.state.connections[a.connection_id];
  const std::uint64_t answered = kT0 + resend + 10;
  s.Datagram(
      a.Keepalive(5, static_cast<std::uint16_t>(conn.control.first_id() + conn.control.count())),
      a.address, answered);
  s.sink.sent.clear();
  s.core.timers.Tick(answered + heartbeat - 1, false);
  EXPECT_TRUE(s.sink.To(a.address).empty());
  s.core.timers.Tick(answered + heartbeat, false);
  const auto to_a = s.sink.To(a.address);
  EXPECT_TRUE(ControlsFor(a, to_a, 4).empty());
  const auto pings = Plaintexts(a, to_a, PacketType::kKeepalive);
  ASSERT_EQ(pings.size(), 1u);
  protocol::ServerKeepalive k;
  ASSERT_EQ(a.codec.ReadServerKeepalive(pings[0], &k), DropReason::kNone);
  EXPECT_EQ(k.echoed_client_time_us, 0u);  // Unprompted.
}

TEST_F(JoinedMembers, AgonesGetsAHealthStampEveryTickAndTheSummedLoadOnceASecond) {
  s.links.agones = true;
  for (std::uint64_t tick = 0; tick < 300; ++tick) s.core.timers.Tick(kT0 + 10'000 * tick, false);
  EXPECT_EQ(s.links.alive_calls, 300);
  EXPECT_EQ(s.links.last_alive_us, kT0 + std::uint64_t{10'000} * 299);
  // At 0, 1 s and 2 s: three sums of every thread's counters, not 300.
  EXPECT_EQ(s.links.totals, 3);
  EXPECT_EQ(s.links.load_calls, 3);
  EXPECT_EQ(s.links.load_sessions, 2);
  EXPECT_EQ(s.links.load_participants, 4);
}

TEST_F(JoinedMembers, DrainingTellsEveryMemberToMoveOnceAndStopsWhenTheDeadlinePasses) {
  s.links.drain = true;
  s.links.deadline_us = kT0 + 1'000'000;
  s.core.timers.Tick(kT0 + 10, false);
  for (TestClient* c : {&a, &b, &viewer, &stranger})
    EXPECT_EQ(Disconnects(*c, s.sink.To(c->address)),
              std::vector(3, protocol::DisconnectReason::kMove));
  EXPECT_EQ(s.links.stops, 0);  // Members remain and the deadline is ahead.
  s.sink.sent.clear();
  s.core.timers.Tick(kT0 + 20, false);
  EXPECT_TRUE(Disconnects(a, s.sink.To(a.address)).empty());  // Told once.
  s.core.timers.Tick(kT0 + 1'000'000, false);
  EXPECT_EQ(s.links.stops, 1);
}

TEST_F(JoinedMembers, DrainingStopsAsSoonAsEveryMemberHasGone) {
  s.links.drain = true;
  s.core.timers.Tick(kT0 + 10, false);
  for (TestClient* c : {&a, &b, &viewer}) s.Datagram(c->Disconnect(), c->address, kT0 + 20);
  s.core.timers.Tick(kT0 + 30, false);
  EXPECT_EQ(s.links.stops, 0);
  s.Datagram(stranger.Disconnect(), stranger.address, kT0 + 40);
  s.core.timers.Tick(kT0 + 50, false);
  EXPECT_EQ(s.links.stops, 1);
}

TEST_F(JoinedMembers, ASessionAssignedElsewhereIsToldToMove) {
  s.core.timers.MoveElsewhere(protocol::SessionIdFromName("standup"), kT0 + 1);
  for (TestClient* c : {&a, &b, &viewer})
    EXPECT_EQ(Disconnects(*c, s.sink.To(c->address)),
              std::vector(3, protocol::DisconnectReason::kMove));
  EXPECT_TRUE(s.sink.To(stranger.address).empty());
}

}  // namespace
}  // namespace facecast::server
