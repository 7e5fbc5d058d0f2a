// Integration tests on loopback with real UDP sockets: an in-process server and real clients.
#include <set>

#include "net_test_util.h"

namespace facecast::testing {
namespace {

using client::Client;
using client::Event;
using protocol::Role;

class Session : public ServerFixture {
 protected:
  static std::set<std::uint32_t> RosterIds(Client& c) {
    std::set<std::uint32_t> ids;
    for (const auto& m : c.Roster()) ids.insert(m.participant_id);
    return ids;
  }
  static bool SawEvent(Client& c, Event::Kind kind, std::uint32_t id, std::vector<Event>* log) {
    Drain(c, log);
    return Has(*log, kind, id);
  }
};

TEST_F(Session, ThreeParticipantsAndViewerSeeEachOtherAndNobodyElse) {
  auto p1 = Connect(Token("room", 1));
  auto p2 = Connect(Token("room", 2));
  auto p3 = Connect(Token("room", 3));
  auto viewer = Connect(Token("room", 50, Role::kSubscribe));
  auto outsider = Connect(Token("other", 9));
  std::vector<Client*> room = {p1.get(), p2.get(), p3.get(), viewer.get()};
  ASSERT_TRUE(WaitFor(
      [&] {
        for (Client* c : room) {
          if (RosterIds(*c).size() != 3) return false;
        }
        return outsider->state() == client::State::kConnected;
      },
      5000));
  EXPECT_EQ(RosterIds(*p1), (std::set<std::uint32_t>{2, 3, 50}));
  EXPECT_EQ(RosterIds(*viewer), (std::set<std::uint32_t>{1, 2, 3}));
  EXPECT_TRUE(RosterIds(*outsider).empty());

  Publisher pub1(p1.get(), 1, 100), pub2(p2.get(), 2, 100), pub3(p3.get(), 3, 100),
      pub9(outsider.get(), 9, 100);
  EXPECT_FALSE(viewer->Publish(TestFrame(50, 0, NowUs(), 0.5f)));  // Subscribe-only.
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  const std::uint64_t now = NowUs();
  for (Client* c : room) {
    for (std::uint32_t id : {1u, 2u, 3u}) {
      Frame f;
      const bool self =
          (c == p1.get() && id == 1) || (c == p2.get() && id == 2) || (c == p3.get() && id == 3);
      if (self) {
        EXPECT_FALSE(c->Sample(id, now, &f));
        continue;
      }
      ASSERT_TRUE(c->Sample(id, now, &f)) << "participant " << id;
      EXPECT_EQ(f.participant_id, id);
      EXPECT_NEAR(f.weights[0], id / 100.0f, 1.0f / 1023);  // It is id's stream, not another's.
    }
    Frame f;
    EXPECT_FALSE(c->Sample(9, now, &f));  // Never the other session's frames.
  }
  Frame unused;
  EXPECT_FALSE(outsider->Sample(1, now, &unused));
  EXPECT_EQ(outsider->stats().frames_received, 0u);
  pub1.Stop();
  pub2.Stop();
  pub3.Stop();
  pub9.Stop();
  // The viewer received from three publishers, each publisher from two.
  EXPECT_GT(viewer->stats().frames_received, 3 * 50u);
  const auto& counters = server_->get().counters();
  EXPECT_EQ(counters.frames_received.Get(), pub1.sent() + pub2.sent() + pub3.sent() + pub9.sent());
  // Room frames go to 3 others each; the other session has nobody to relay to.
  EXPECT_EQ(counters.frames_relayed.Get(), 3 * (pub1.sent() + pub2.sent() + pub3.sent()));
  EXPECT_EQ(counters.drops[static_cast<int>(protocol::DropReason::kForbidden)].Get(), 0u);
  // Clock offset: server and clients share this machine's steady clock, so the truth is 0 and the
  // estimate's error is bounded by half the round trip of the sample it came from.
  for (Client* c : room) {
    const auto clock = c->clock();
    EXPECT_TRUE(clock.valid);
    EXPECT_GE(clock.samples, 4);  // Pings go on while frames flow.
    EXPECT_GT(clock.rtt_us,
              0);  // No wall-clock bound: under load a loopback round trip can take long.
    EXPECT_LE(std::abs(clock.offset_us), clock.rtt_us / 2 + 50) << "rtt " << clock.rtt_us;
  }
}

TEST_F(Session, JoinLeaveAndTimeoutReachEveryone) {
  auto p1 = Connect(Token("room", 1));
  auto p2 = Connect(Token("room", 2));
  ASSERT_TRUE(
      WaitFor([&] { return RosterIds(*p1).size() == 1 && RosterIds(*p2).size() == 1; }, 5000));
  std::vector<Event> log1, log2;
  auto p3 = Connect(Token("room", 3));
  ASSERT_TRUE(WaitFor(
      [&] {
        return SawEvent(*p1, Event::kJoined, 3, &log1) && SawEvent(*p2, Event::kJoined, 3, &log2);
      },
      5000));
  p3->Close();
  ASSERT_TRUE(WaitFor(
      [&] {
        return SawEvent(*p1, Event::kLeft, 3, &log1) && SawEvent(*p2, Event::kLeft, 3, &log2);
      },
      5000));
  EXPECT_EQ(RosterIds(*p1), (std::set<std::uint32_t>{2}));

  // A participant that goes silent (its engine is never updated again) times out after 1 s.
  client::EngineOptions o;
  o.token = Token("room", 4, Role::kPublish, /*timeout_s=*/1);
  client::Engine silent(o);
  ASSERT_TRUE(silent.Open(NowUs()).ok());
  ASSERT_TRUE(WaitFor(
      [&] {
        silent.Update(NowUs());
        return silent.state() == client::State::kConnected;
      },
      5000));
  ASSERT_TRUE(WaitFor([&] { return SawEvent(*p1, Event::kJoined, 4, &log1); }, 5000));
  const std::uint64_t silent_since = NowUs();
  ASSERT_TRUE(WaitFor(
      [&] {
        return SawEvent(*p1, Event::kTimedOut, 4, &log1) &&
               SawEvent(*p2, Event::kTimedOut, 4, &log2);
      },
      5000));
  EXPECT_GE(NowUs() - silent_since, 500'000u);  // Not at once: after the 1 s of silence.
  EXPECT_EQ(server_->get().counters().timeouts.Get(), 1u);
  EXPECT_EQ(RosterIds(*p2), (std::set<std::uint32_t>{1}));
}

TEST_F(Session, ServerRestartAndReconnect) {
  auto p1 = Connect(Token("room", 1));
  auto p2 = Connect(Token("room", 2));
  ASSERT_TRUE(
      WaitFor([&] { return RosterIds(*p1).size() == 1 && RosterIds(*p2).size() == 1; }, 5000));
  const std::uint16_t port = server_->port();
  std::vector<Event> log1;
  server_->Stop();  // Graceful: the clients are told.
  ASSERT_TRUE(WaitFor([&] { return SawEvent(*p1, Event::kDisconnected, 1, &log1); }, 3000));
  bool told_stopping = false;
  for (const Event& e : log1)
    told_stopping |=
        e.kind == Event::kDisconnected && e.reason == protocol::DisconnectReason::kServerStopping;
  EXPECT_TRUE(told_stopping);
  server::Config config;
  config.listen = "127.0.0.1:" + std::to_string(port);
  server_ = std::make_unique<TestServer>(key_, config);
  server_->Start();
  ASSERT_TRUE(
      WaitFor([&] { return RosterIds(*p1).size() == 1 && RosterIds(*p2).size() == 1; }, 8000));
  EXPECT_EQ(p1->state(), client::State::kConnected);
  Publisher pub(p1.get(), 1, 100);
  Frame f;
  EXPECT_TRUE(WaitFor([&] { return p2->Sample(1, NowUs(), &f); }, 3000));
  EXPECT_GE(p1->stats().connects, 2u);
}

TEST_F(Session, NatRebindingKeepsTheSession) {
  auto p1 = Connect(Token("room", 1));
  auto p2 = Connect(Token("room", 2));
  ASSERT_TRUE(WaitFor([&] { return RosterIds(*p2).size() == 1; }, 5000));
  Publisher pub(p1.get(), 1, 100);
  ASSERT_TRUE(WaitFor([&] { return p2->stats().frames_received > 10; }, 3000));
  ASSERT_TRUE(p1->SimulateAddressChange().ok());
  const std::uint64_t before = p2->stats().frames_received;
  ASSERT_TRUE(WaitFor([&] { return p2->stats().frames_received > before + 50; }, 3000));
  EXPECT_EQ(server_->get().counters().address_changes.Get(), 1u);
  EXPECT_EQ(server_->get().counters().connections_accepted.Get(), 2u);  // No new connection.
  EXPECT_EQ(p1->stats().connects, 1u);
  // And p1 still receives (the server sends to its new address).
  Publisher pub2(p2.get(), 2, 100);
  Frame f;
  EXPECT_TRUE(WaitFor([&] { return p1->Sample(2, NowUs(), &f); }, 3000));
}

// Two holders of one token: the newer connection replaces the older in place, and the older client
// stops (Disconnect(4 replaced) -> kClosed) instead of replacing it back forever (PROTOCOL.md).
TEST_F(Session, AReplacedClientStopsInsteadOfReplacingBack) {
  const protocol::ConnectToken token = Token("room", 1);
  auto first = Connect(token);
  auto other = Connect(Token("room", 2));
  ASSERT_TRUE(WaitFor([&] { return first->state() == client::State::kConnected; }, 5000));
  auto second = Connect(token);
  std::vector<Event> log;
  ASSERT_TRUE(WaitFor([&] { return SawEvent(*first, Event::kDisconnected, 1, &log); }, 5000));
  bool replaced = false;
  for (const Event& e : log)
    replaced |= e.kind == Event::kDisconnected && e.reason == protocol::DisconnectReason::kReplaced;
  EXPECT_TRUE(replaced);
  EXPECT_TRUE(WaitFor([&] { return second->state() == client::State::kConnected; }, 3000));
  // Well past the 250 ms reconnect delay: still one replacement, the first still closed.
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(first->state(), client::State::kClosed);
  EXPECT_EQ(second->state(), client::State::kConnected);
  EXPECT_EQ(server_->get().counters().connections_replaced.Get(), 1u);
  EXPECT_EQ(RosterIds(*other), (std::set<std::uint32_t>{1}));
  // The application may take the place back on purpose.
  first->SetToken(token);
  EXPECT_TRUE(WaitFor([&] { return first->state() == client::State::kConnected; }, 3000));
  EXPECT_TRUE(WaitFor([&] { return second->state() == client::State::kClosed; }, 3000));
}

TEST_F(Session, ExpiredTokenAsksForANewOne) {
  protocol::ConnectToken t = Token("room", 1);
  t.expire_unix_s = protocol::UnixNowSeconds() - 1;  // The client notices from the public part.
  auto c = Connect(t);
  std::vector<Event> log;
  ASSERT_TRUE(WaitFor([&] { return SawEvent(*c, Event::kNeedToken, 1, &log); }, 3000));
  EXPECT_EQ(c->state(), client::State::kNeedToken);
  c->SetToken(Token("room", 1));
  EXPECT_TRUE(WaitFor([&] { return c->state() == client::State::kConnected; }, 3000));
}

TEST_F(Session, ServerDeniesExpiredTokensAndFullSessions) {
  // An expired token that is otherwise genuine: the server answers Denied(token expired), 43 bytes
  // (less than the 256-byte request), readable only with the token's server-to-client key.
  const int fd = BindLoopback();
  const sockaddr_in server = Loopback(server_->port());
  protocol::TokenRequest r;
  r.server_address = server_->address();
  r.session_name = "room";
  r.participant_id = 5;
  r.ttl_s = 10;
  const protocol::ConnectToken old =
      *protocol::IssueToken(r, key_, protocol::UnixNowSeconds() - 100);
  std::uint8_t buf[protocol::kMaxDatagramBytes];
  const protocol::ConnectionRequest request{old.expire_unix_s, old.nonce, old.sealed, {}};
  ::sendto(fd, buf, protocol::WriteConnectionRequest(request, buf), 0,
           reinterpret_cast<const sockaddr*>(&server), sizeof server);
  pollfd p{fd, POLLIN, 0};
  ASSERT_EQ(::poll(&p, 1, 2000), 1);
  const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
  ASSERT_EQ(n, static_cast<ssize_t>(protocol::kDeniedBytes));
  protocol::DenyReason reason;
  protocol::PlaintextCodec codec;
  ASSERT_TRUE(Ok(codec.ReadDenied(std::span(buf, static_cast<std::size_t>(n)),
                                  old.server_to_client_key, &reason)));
  EXPECT_EQ(reason, protocol::DenyReason::kTokenExpired);
  EXPECT_FALSE(Ok(codec.ReadDenied(std::span(buf, static_cast<std::size_t>(n)),
                                   old.client_to_server_key, &reason)));
  ::close(fd);

  // A full session: the third member of a two-member session is told so, and retries.
  server_->Stop();
  server::Config config;
  config.max_participants = 2;
  config.control_queue = 8;
  server_ = std::make_unique<TestServer>(key_, config);
  server_->Start();
  auto a = Connect(Token("room", 1));
  auto b = Connect(Token("room", 2));
  ASSERT_TRUE(WaitFor([&] { return a->Roster().size() == 1; }, 5000));
  auto c = Connect(Token("room", 3));
  std::vector<Event> log;
  ASSERT_TRUE(WaitFor(
      [&] {
        Event e;
        while (c->PollEvent(&e)) log.push_back(e);
        for (const Event& x : log) {
          if (x.kind == Event::kDenied && x.deny_reason == protocol::DenyReason::kSessionFull)
            return true;
        }
        return false;
      },
      3000));
  EXPECT_NE(c->state(), client::State::kConnected);
  // Another session on the same server is not affected.
  auto d = Connect(Token("other", 3));
  EXPECT_TRUE(WaitFor([&] { return d->state() == client::State::kConnected; }, 3000));
  // When a member leaves, the waiting one gets in on its next try.
  b->Close();
  EXPECT_TRUE(WaitFor(
      [&] { return c->state() == client::State::kConnected && c->Roster().size() == 1; }, 5000));
}

}  // namespace
}  // namespace facecast::testing
