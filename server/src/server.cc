#include "facecast/server/server.h"

#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <time.h>

#include <algorithm>
#include <asio.hpp>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "agones.h"
#include "control_queue.h"
#include "directory.h"
#include "facecast/protocol/rate_limiter.h"
#include "facecast/protocol/replay_window.h"
#include "facecast/shared/clock.h"
#include "facecast/shared/endpoint.h"
#include "facecast/shared/log.h"
#include "metrics.h"
#include "session_directory.h"
#include "session_table.h"
#include "steering.h"
#include "udp_batch.h"

namespace facecast::server {

using protocol::DropReason;
using protocol::PacketType;

std::uint64_t Counters::Dropped() const {
  std::uint64_t total = 0;
  for (const Counter& c : drops) total += c.Get();
  return total;
}

namespace {

struct Connection {
  bool used = false;
  bool dirty = false;  // Control messages to send at the end of this batch.
  bool overflowed =
      false;  // Its control queue filled up: it does not ack; drop it on the next tick.
  int session = -1;
  std::uint8_t slot = 0;
  std::uint32_t participant_id = 0;
  protocol::Role role = protocol::Role::kPublish;
  RawAddress address;
  protocol::ConnectionKeys keys;
  protocol::ChallengeNonce handshake_nonce{};
  std::uint64_t send_sequence = 1;
  protocol::ReplayWindow replay;
  std::uint64_t last_recv_us = 0, last_send_us = 0, last_control_send_us = 0, timeout_us = 0;
  protocol::TokenBucket limiter;
  ControlQueue control;  // Roster messages not yet acked (its reliable control channel).
};

struct RelayThread;

// A connect request or challenge response that reached a relay thread other than its session's
// owner, verified there and handed over (the owner alone may change its sessions).
struct Handoff {
  bool response = false;  // false: a ConnectionRequest to answer with a Challenge.
  int hops = 0;
  RawAddress from;
  protocol::ConnectionRequest request;  // request
  protocol::PrivateToken token;         // request
  protocol::ChallengeToken challenge;   // response
  protocol::ChallengeNonce nonce{};     // response
};

// What every relay thread reads: the config, the keys, which thread owns which session, and each
// other (for hand-offs and the summed counters).
struct Shared {
  Config config;
  protocol::Key shared_key{};
  protocol::Key challenge_key{};
  int threads = 1;
  int sessions_per_thread = 0;
  SessionDirectory owners;
  // The session directory on Redis (directory.h), when configured: each relay thread hands it its
  // part of the snapshot; its own thread does all Redis I/O.
  std::unique_ptr<Directory> directory;
  std::unique_ptr<AgonesSdk> agones;  // --agones: the SDK sidecar (agones.h); relay 0 feeds it.
  // SIGTERM with a directory or Agones: no handshakes, members told to move, exit once they have
  // gone.
  std::atomic<bool> draining{false};
  std::atomic<std::uint64_t> drain_deadline_us{0};
  std::vector<std::unique_ptr<RelayThread>> relays;
  std::function<void()> stop_all;  // Tells every relay thread to stop.

  Shared(const Config& c, const protocol::Key& key, int n)
      : config(c),
        shared_key(key),
        threads(n),
        sessions_per_thread((c.max_sessions + n - 1) / n),
        owners(c.max_sessions, n, (c.max_sessions + n - 1) / n) {}
  // The sum of every relay thread's counters (allocates nothing).
  void Total(Counters* out) const;
};

// One relay thread: its own UDP socket (one of the SO_REUSEPORT group when there are several), its
// own io_context, timers, counters, rate limiters and its share of the connections and sessions.
// Everything here is touched by this thread only, except the counters (relaxed atomics, read by
// anyone) and the io_context (hand-offs are posted to it).
struct RelayThread {
  Shared& shared;
  const Config& config;
  const int index;
  asio::io_context io{1};
  asio::ip::udp::socket socket{io};
  asio::steady_timer timer{io};
  bool stopping = false;
  Counters counters;
  RateLimitedLog drop_log{5, std::chrono::seconds(10)};
  std::uint64_t last_stats_us = 0;

  protocol::SourceRateLimiter source_limiter;
  protocol::SourceRateLimiter handshake_limiter;

  std::vector<Connection> connections;
  std::vector<std::uint16_t> free_connections;
  SessionTable sessions;  // Sized from the config at construction.
  std::vector<protocol::RosterMessage> queue_storage;
  std::vector<std::uint16_t> dirty;

  // recvmmsg/sendmmsg buffers; sized in Allocate().
  std::unique_ptr<UdpBatch> udp;
  std::uint64_t batch_recv_us = 0;
  std::uint64_t pending_latency_frames = 0;
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> plain{};
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> control_plain{};  // Plaintexts we write.
  protocol::PlaintextCodec codec;  // Reused protobuf messages: no allocation once warm.
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> relay_plain{};

  RelayThread(Shared& s, int i)
      : shared(s),
        config(s.config),
        index(i),
        source_limiter(config.rate_buckets, config.source_rate, config.source_burst, RandomU64()),
        handshake_limiter(config.rate_buckets, config.handshake_rate, config.handshake_burst,
                          RandomU64()),
        sessions(s.sessions_per_thread, config.max_participants) {}

  static std::uint64_t RandomU64() {
    std::uint8_t b[8];
    protocol::RandomBytes(b);
    return protocol::GetU64(b);
  }

  void Allocate() {
    const int n = shared.sessions_per_thread * config.max_participants;
    connections.resize(n);
    queue_storage.resize(static_cast<std::size_t>(n) * config.control_queue);
    for (int i = 0; i < n; ++i)
      connections[i].control = ControlQueue(
          std::span(queue_storage)
              .subspan(static_cast<std::size_t>(i) * config.control_queue, config.control_queue));
    free_connections.reserve(n);
    for (int i = n - 1; i >= 0; --i) free_connections.push_back(static_cast<std::uint16_t>(i));
    dirty.reserve(n);
    // A received batch can fan out to every other member of a session, plus control and handshakes.
    const int send_capacity = config.recv_batch * (config.max_participants + 2) + 64;
    udp = std::make_unique<UdpBatch>(config.recv_batch, send_capacity);
  }

  // --- sending
  // --------------------------------------------------------------------------------------
  std::span<std::uint8_t> BeginSend() {
    FlushResult r;
    std::span<std::uint8_t> buffer = udp->BeginSend(socket.native_handle(), &r);
    Count(r);
    return buffer;
  }
  void CommitSend(const RawAddress& to, std::size_t size) { udp->CommitSend(to, size); }
  void Count(const FlushResult& r) {
    counters.packets_out.Add(static_cast<std::uint64_t>(r.sent));
    counters.bytes_out.Add(r.bytes);
    counters.drops[static_cast<int>(DropReason::kSendFailed)].Add(
        static_cast<std::uint64_t>(r.failed));
  }
  void FlushSends() {
    Count(udp->Flush(socket.native_handle()));
    if (pending_latency_frames > 0) {
      ObserveRelayLatency(counters, NowUs() - batch_recv_us, pending_latency_frames);
      pending_latency_frames = 0;
    }
  }
  void SendEncrypted(Connection& c, PacketType type, std::span<const std::uint8_t> plaintext,
                     std::uint64_t now) {
    auto buf = BeginSend();
    const std::size_t n = protocol::WriteEncrypted(type, false, 0, c.send_sequence++, plaintext,
                                                   c.keys.server_to_client, buf);
    CommitSend(c.address, n);
    c.last_send_us = now;
  }
  void SendDisconnect(Connection& c, protocol::DisconnectReason reason, std::uint64_t now,
                      int copies) {
    const std::size_t size = codec.WriteDisconnect(reason, control_plain);
    for (int i = 0; i < copies; ++i) {
      SendEncrypted(c, PacketType::kDisconnect, std::span(control_plain.data(), size), now);
    }
  }
  void SendWelcome(Connection& c, std::uint64_t now) {
    protocol::Welcome w;
    // Global ids: local index * threads + this thread, so the steering filter finds the owner from
    // the id alone.
    w.connection_id =
        static_cast<std::uint16_t>((&c - connections.data()) * shared.threads + index);
    w.slot = c.slot;
    w.max_participants = static_cast<std::uint8_t>(config.max_participants);
    w.timeout_ms = static_cast<std::uint32_t>(c.timeout_us / 1000);
    w.heartbeat_ms = static_cast<std::uint32_t>(config.heartbeat_ms);
    w.server_time_us = now;
    const std::size_t size = codec.WriteWelcome(w, control_plain);
    SendEncrypted(c, PacketType::kWelcome, std::span(control_plain.data(), size), now);
  }
  void SendDenied(protocol::DenyReason reason, const protocol::Key& s2c_token_key,
                  const RawAddress& to) {
    protocol::TokenNonce nonce;
    protocol::RandomBytes(nonce);
    auto buf = BeginSend();
    CommitSend(to, codec.WriteDenied(reason, nonce, s2c_token_key, buf));
    counters.denied_sent.Add();
  }

  // --- control channel
  // ------------------------------------------------------------------------------
  void QueueControl(Connection& c, const protocol::RosterMessage& m) {
    if (!c.control.Push(m)) {
      c.overflowed = true;
      return;
    }
    if (!c.dirty) {
      c.dirty = true;
      dirty.push_back(static_cast<std::uint16_t>(&c - connections.data()));
    }
  }
  void SendControl(Connection& c, std::uint64_t now) {
    if (c.control.count() == 0) return;
    protocol::RosterMessage messages[protocol::kMaxControlMessagesPerPacket];
    const int n = c.control.Oldest(messages);
    const std::size_t size =
        codec.WriteControl(c.control.first_id(), std::span(messages, n), control_plain);
    SendEncrypted(c, PacketType::kControl, std::span(control_plain.data(), size), now);
    c.last_control_send_us = now;
    counters.control_sent.Add();
  }
  void FlushDirty(std::uint64_t now) {
    for (std::uint16_t local : dirty) {
      Connection& c = connections[local];
      c.dirty = false;
      if (c.used) SendControl(c, now);
    }
    dirty.clear();
  }
  void Ack(Connection& c, std::uint16_t next_expected) { c.control.Ack(next_expected); }
  void Broadcast(int session, const protocol::RosterMessage& m, int except) {
    for (int slot = 0; slot < config.max_participants; ++slot) {
      const int ci = sessions.connection(session, slot);
      if (ci >= 0 && ci != except) QueueControl(connections[ci], m);
    }
  }

  // --- sessions and connections
  // ---------------------------------------------------------------------
  void UpdateGauges() {
    counters.sessions.Set(static_cast<std::uint64_t>(sessions.open_count()));
    counters.participants.Set(connections.size() - free_connections.size());
  }

  void InitConnection(Connection& c, int session, int slot, const protocol::ChallengeToken& ct,
                      const protocol::ChallengeNonce& nonce, const RawAddress& from,
                      std::uint64_t now) {
    c.used = true;
    c.overflowed = false;
    c.session = session;
    c.slot = static_cast<std::uint8_t>(slot);
    c.participant_id = ct.token.participant_id;
    c.role = ct.token.role;
    c.address = from;
    c.keys = protocol::DeriveConnectionKeys(ct.token.client_to_server_key,
                                            ct.token.server_to_client_key, ct.client_salt, nonce);
    c.handshake_nonce = nonce;
    c.send_sequence = 1;
    c.replay.Reset();
    c.last_recv_us = now;
    c.last_send_us = now;
    c.last_control_send_us = now;
    c.timeout_us = std::min<std::uint64_t>(std::uint64_t{ct.token.timeout_s} * 1'000'000,
                                           std::uint64_t(config.timeout_ms) * 1000);
    c.limiter = protocol::TokenBucket(config.participant_rate, config.participant_burst);
    c.limiter.Reset(now);
    c.control.Reset();
  }

  void QueueSnapshot(Connection& c) {
    for (int slot = 0; slot < config.max_participants; ++slot) {
      const int ci = sessions.connection(c.session, slot);
      if (ci < 0) continue;
      const Connection& m = connections[ci];
      QueueControl(c, {protocol::RosterKind::kJoin, m.slot, m.role, m.participant_id});
    }
  }

  void RemoveConnection(Connection& c, protocol::RosterKind kind, std::uint64_t now) {
    sessions.Leave(c.session, c.slot);
    c.used = false;
    free_connections.push_back(static_cast<std::uint16_t>(&c - connections.data()));
    const protocol::RosterMessage m{kind, c.slot, c.role, c.participant_id};
    Broadcast(c.session, m, -1);
    CloseIfEmpty(c.session);
    UpdateGauges();
    FACECAST_LOG_INFO("participant %u %s (session %s, %d left)", c.participant_id,
                      kind == protocol::RosterKind::kTimeout ? "timed out" : "left",
                      sessions.label(c.session).text, sessions.members(c.session));
    (void)now;
  }

  // --- receiving
  // ------------------------------------------------------------------------------------
  void Drop(DropReason reason, const RawAddress& from) {
    counters.drops[static_cast<int>(reason)].Add();
    std::uint64_t suppressed = 0;
    if (GetLogLevel() <= LogLevel::kDebug && drop_log.Allow(&suppressed)) {
      char host[64] = "?";
      asio::ip::udp::endpoint ep;
      std::memcpy(ep.data(), &from.storage,
                  std::min<std::size_t>(from.length, sizeof(sockaddr_in6)));
      std::snprintf(host, sizeof host, "%s:%u", ep.address().to_string().c_str(), ep.port());
      FACECAST_LOG_DEBUG("dropped a datagram from %s: %s (%llu similar lines suppressed)", host,
                         protocol::ToString(reason), static_cast<unsigned long long>(suppressed));
    }
  }

  void HandleDatagram(std::span<const std::uint8_t> d, bool truncated, const RawAddress& from,
                      std::uint64_t now) {
    counters.packets_in.Add();
    counters.bytes_in.Add(d.size());
    if (truncated || d.size() > protocol::kMaxDatagramBytes)
      return Drop(DropReason::kTooLarge, from);
    const protocol::AddressBytes ab = from.Bytes();
    if (!source_limiter.Allow(ab.data(), ab.size(), now))
      return Drop(DropReason::kRateLimited, from);
    protocol::Header h;
    const DropReason r = protocol::ReadHeader(d, true, &h);
    if (r != DropReason::kNone) return Drop(r, from);
    switch (h.type) {
      case PacketType::kConnectionRequest:
        return HandleRequest(d, from, ab, now);
      case PacketType::kChallengeResponse:
        return HandleResponse(d, from, ab, now);
      default:
        return HandleEncrypted(d, h, from, now);
    }
  }

  // Closes session `s` when nobody is left, and gives up its ownership.
  void CloseIfEmpty(int s) {
    sessions.CloseIfEmpty(s);
    if (!sessions.open(s)) shared.owners.Release(sessions.id(s), index);
  }

  // Hands a verified handshake to the relay thread that owns (or will own) its session.
  void Forward(int owner, Handoff h) {
    ++h.hops;
    RelayThread* to = shared.relays[static_cast<std::size_t>(owner)].get();
    asio::post(to->io, [to, h] { to->Receive(h); });
  }
  void Receive(const Handoff& h) {
    if (stopping) return;
    const std::uint64_t now = NowUs();
    if (h.response) {
      Admit(h, now);
    } else {
      Offer(h, now);
    }
    FlushDirty(now);
    FlushSends();
  }

  void HandleRequest(std::span<const std::uint8_t> d, const RawAddress& from,
                     const protocol::AddressBytes& ab, std::uint64_t now) {
    if (!handshake_limiter.Allow(ab.data(), ab.size(), now))
      return Drop(DropReason::kRateLimited, from);
    Handoff h;
    h.from = from;
    DropReason r = protocol::ReadConnectionRequest(d, &h.request);
    if (r != DropReason::kNone) return Drop(r, from);
    r = protocol::OpenPrivateToken(h.request.sealed_token, h.request.expire_unix_s,
                                   h.request.token_nonce, shared.shared_key, &h.token);
    if (r != DropReason::kNone) return Drop(r, from);
    Offer(h, now);
  }

  // A verified connect request: a Challenge, or Denied when its session (or the server) is full.
  // Asked of the session's owner, which alone knows how full the session is.
  void Offer(const Handoff& h, std::uint64_t now) {
    const protocol::PrivateToken& token = h.token;
    if (h.request.expire_unix_s <= protocol::UnixNowSeconds()) {
      Drop(DropReason::kTokenExpired, h.from);
      return SendDenied(protocol::DenyReason::kTokenExpired, token.server_to_client_key, h.from);
    }
    if (shared.draining.load()) {  // Not even members coming back: they were told to move.
      Drop(DropReason::kServerFull, h.from);
      return SendDenied(protocol::DenyReason::kServerFull, token.server_to_client_key, h.from);
    }
    const int owner = shared.owners.Owner(token.session_id);
    if (owner >= 0 && owner != index && h.hops == 0) return Forward(owner, h);
    const int si = owner == index ? sessions.Find(token.session_id) : -1;
    if (si >= 0) {
      if (sessions.FindMember(si, token.participant_id) < 0 &&
          sessions.members(si) >= config.max_participants) {
        Drop(DropReason::kServerFull, h.from);
        return SendDenied(protocol::DenyReason::kSessionFull, token.server_to_client_key, h.from);
      }
    } else if (owner < 0 && !shared.owners.HasRoom()) {
      Drop(DropReason::kServerFull, h.from);
      return SendDenied(protocol::DenyReason::kServerFull, token.server_to_client_key, h.from);
    }
    protocol::ChallengeToken ct{token, h.request.expire_unix_s, now, h.request.client_salt};
    protocol::ChallengeNonce nonce;
    protocol::RandomBytes(nonce);
    auto buf = BeginSend();
    CommitSend(h.from,
               protocol::WriteChallenge(ct, nonce, shared.challenge_key, h.from.Bytes(), buf));
    counters.challenges_sent.Add();
  }

  void HandleResponse(std::span<const std::uint8_t> d, const RawAddress& from,
                      const protocol::AddressBytes& ab, std::uint64_t now) {
    if (!handshake_limiter.Allow(ab.data(), ab.size(), now))
      return Drop(DropReason::kRateLimited, from);
    Handoff h;
    h.response = true;
    h.from = from;
    protocol::SealedChallenge sealed;
    DropReason r =
        protocol::ReadChallengeBytes(d, PacketType::kChallengeResponse, &h.nonce, &sealed);
    if (r != DropReason::kNone) return Drop(r, from);
    protocol::ChallengeToken& ct = h.challenge;
    if (!protocol::Ok(protocol::OpenChallenge(h.nonce, sealed, shared.challenge_key, ab, &ct)) ||
        ct.issued_us > now || now - ct.issued_us > std::uint64_t(config.challenge_ttl_ms) * 1000) {
      return Drop(DropReason::kChallengeInvalid, from);
    }
    if (ct.token_expire_unix_s <= protocol::UnixNowSeconds()) {
      Drop(DropReason::kTokenExpired, from);
      return SendDenied(protocol::DenyReason::kTokenExpired, ct.token.server_to_client_key, from);
    }
    Admit(h, now);
  }

  // A verified challenge response: the member joins (or rejoins) its session on the thread that
  // owns it, placing the session on the least loaded thread when it is new.
  void Admit(const Handoff& h, std::uint64_t now) {
    const protocol::ChallengeToken& ct = h.challenge;
    const RawAddress& from = h.from;
    // A draining server keeps its sessions until their members have moved, but opens no new one.
    if (shared.draining.load() && shared.owners.Owner(ct.token.session_id) < 0) {
      Drop(DropReason::kServerFull, from);
      return SendDenied(protocol::DenyReason::kServerFull, ct.token.server_to_client_key, from);
    }
    const int owner = shared.owners.Place(ct.token.session_id);
    if (owner < 0) {
      Drop(DropReason::kServerFull, from);
      return SendDenied(protocol::DenyReason::kServerFull, ct.token.server_to_client_key, from);
    }
    if (owner != index) {
      // The owner changed under a hand-off only if the session closed and reopened meanwhile.
      if (h.hops < 3) return Forward(owner, h);
      return Drop(DropReason::kUnexpected, from);
    }
    int si = sessions.Find(ct.token.session_id);
    if (si < 0) si = sessions.Open(ct.token.session_id, ct.token.session_name);
    if (si >= 0) sessions.LearnName(si, ct.token.session_name);
    if (si < 0) {
      shared.owners.Release(ct.token.session_id, index);
      Drop(DropReason::kServerFull, from);
      return SendDenied(protocol::DenyReason::kServerFull, ct.token.server_to_client_key, from);
    }
    const protocol::ChallengeNonce& nonce = h.nonce;
    const int existing = sessions.FindMember(si, ct.token.participant_id);
    if (existing >= 0) {
      Connection& c = connections[existing];
      if (c.handshake_nonce == nonce) return SendWelcome(c, now);  // A repeated response.
      // The same participant again (its client restarted or it lost the Welcome): new keys, same
      // slot.
      if (!(c.address == from)) SendDisconnect(c, protocol::DisconnectReason::kReplaced, now, 1);
      InitConnection(c, si, c.slot, ct, nonce, from, now);
      counters.connections_replaced.Add();
      FACECAST_LOG_INFO("participant %u of session %s replaced by a new connection (slot %d)",
                        c.participant_id, sessions.label(si).text, c.slot);
      SendWelcome(c, now);
      QueueSnapshot(c);
      return;
    }
    const int slot = sessions.FreeSlot(si);
    if (slot < 0 || free_connections.empty()) {
      CloseIfEmpty(si);
      Drop(DropReason::kServerFull, from);
      return SendDenied(
          slot < 0 ? protocol::DenyReason::kSessionFull : protocol::DenyReason::kServerFull,
          ct.token.server_to_client_key, from);
    }
    const std::uint16_t ci = free_connections.back();
    free_connections.pop_back();
    Connection& c = connections[ci];
    InitConnection(c, si, slot, ct, nonce, from, now);
    sessions.Join(si, slot, ci, c.participant_id);
    counters.connections_accepted.Add();
    UpdateGauges();
    SendWelcome(c, now);
    Broadcast(si, {protocol::RosterKind::kJoin, c.slot, c.role, c.participant_id}, ci);
    QueueSnapshot(c);
    FACECAST_LOG_INFO("participant %u joined session %s as %s (slot %d, %d members)",
                      c.participant_id, sessions.label(si).text,
                      std::string(protocol::ToString(c.role)).c_str(), slot, sessions.members(si));
  }

  void HandleEncrypted(std::span<const std::uint8_t> d, const protocol::Header& h,
                       const RawAddress& from, std::uint64_t now) {
    // The steering filter sent it here because connection_id % threads is this thread's index.
    const unsigned local = h.connection_id / static_cast<unsigned>(shared.threads);
    if (h.connection_id % static_cast<unsigned>(shared.threads) != static_cast<unsigned>(index) ||
        local >= connections.size() || !connections[local].used) {
      return Drop(DropReason::kUnknownConnection, from);
    }
    Connection& c = connections[local];
    if (!c.replay.Check(h.sequence)) return Drop(DropReason::kReplayed, from);
    const int n = protocol::OpenEncrypted(d, h, c.keys.client_to_server, plain);
    if (n < 0) return Drop(DropReason::kDecryptFailed, from);
    c.replay.Accept(h.sequence);
    if (!c.limiter.Take(now)) return Drop(DropReason::kRateLimited, from);
    c.last_recv_us = now;
    if (!(c.address == from) && h.sequence == c.replay.highest()) {
      // NAT rebinding or roaming: the newest authenticated packet says where the member is now.
      c.address = from;
      counters.address_changes.Add();
      FACECAST_LOG_INFO("participant %u changed address", c.participant_id);
    }
    switch (h.type) {
      case PacketType::kFrame:
        return Relay(c, std::span(plain.data(), n), from, now);
      case PacketType::kKeepalive: {
        protocol::ClientKeepalive ping;
        if (DropReason why = codec.ReadClientKeepalive(std::span(plain.data(), n), &ping);
            why != DropReason::kNone) {
          return Drop(why, from);
        }
        Ack(c, ping.next_control_id);
        const std::size_t size =
            codec.WriteServerKeepalive({ping.client_time_us, now}, control_plain);
        return SendEncrypted(c, PacketType::kKeepalive, std::span(control_plain.data(), size), now);
      }
      case PacketType::kDisconnect: {
        protocol::DisconnectReason reason;
        if (DropReason why = codec.ReadDisconnect(std::span(plain.data(), n), &reason);
            why != DropReason::kNone) {
          return Drop(why, from);
        }
        counters.disconnects.Add();
        return RemoveConnection(c, protocol::RosterKind::kLeave, now);
      }
      default:
        return Drop(DropReason::kBadPrefix, from);
    }
  }

  void Relay(Connection& from_conn, std::span<const std::uint8_t> payload, const RawAddress& from,
             std::uint64_t now) {
    if (from_conn.role != protocol::Role::kPublish) return Drop(DropReason::kForbidden, from);
    if (payload.empty() || payload.size() > protocol::kMaxFramePayload)
      return Drop(DropReason::kMalformed, from);
    counters.frames_received.Add();
    relay_plain[0] = from_conn.slot;
    std::memcpy(&relay_plain[1], payload.data(), payload.size());
    const std::span<const std::uint8_t> out(relay_plain.data(), payload.size() + 1);

    const int self = static_cast<int>(&from_conn - connections.data());
    for (int slot = 0; slot < config.max_participants; ++slot) {
      const int ci = sessions.connection(from_conn.session, slot);
      if (ci < 0 || ci == self) continue;
      SendEncrypted(connections[ci], PacketType::kFrame, out, now);
      counters.frames_relayed.Add();
      ++pending_latency_frames;
    }
  }

  void Drain() {
    for (int round = 0; round < 16; ++round) {
      const int n = udp->Receive(socket.native_handle());
      if (n <= 0) break;
      const std::uint64_t now = NowUs();
      batch_recv_us = now;
      for (int i = 0; i < n; ++i)
        HandleDatagram(udp->datagram(i), udp->truncated(i), udp->from(i), now);
      FlushDirty(now);
      FlushSends();
      if (n < udp->receive_batch()) break;
    }
  }

  void WaitForDatagrams() {
    socket.async_wait(asio::ip::udp::socket::wait_read, [this](const std::error_code& ec) {
      if (ec || stopping) return;
      Drain();
      WaitForDatagrams();
    });
  }

  void Tick() {
    const std::uint64_t now = NowUs();
    for (Connection& c : connections) {
      if (!c.used) continue;
      if (c.overflowed || now - c.last_recv_us > c.timeout_us) {
        SendDisconnect(c, protocol::DisconnectReason::kTimedOut, now, 1);
        counters.timeouts.Add();
        RemoveConnection(c, protocol::RosterKind::kTimeout, now);
        continue;
      }
      if (c.control.count() > 0 &&
          now - c.last_control_send_us >= std::uint64_t(config.control_resend_ms) * 1000) {
        SendControl(c, now);
        counters.control_retransmits.Add();
      }
      if (now - c.last_send_us >= std::uint64_t(config.heartbeat_ms) * 1000) {
        const std::size_t size = codec.WriteServerKeepalive({0, now}, control_plain);
        SendEncrypted(c, PacketType::kKeepalive, std::span(control_plain.data(), size), now);
      }
    }
    FlushDirty(now);
    FlushSends();
    if (shared.directory) DirectoryTick(now);
    if (index == 0 && shared.agones) {
      shared.Total(&stats_total);
      shared.agones->Alive(now);
      shared.agones->SetLoad(static_cast<int>(stats_total.sessions.Get()),
                             static_cast<int>(stats_total.participants.Get()));
    }
    if (shared.draining.load() && !stopping) DrainTick(now);
    if (index == 0 && config.stats_interval_s > 0 &&
        now - last_stats_us >= std::uint64_t(config.stats_interval_s) * 1'000'000) {
      last_stats_us = now;
      shared.Total(&stats_total);
      const Counters& t = stats_total;
      FACECAST_LOG_INFO(
          "stats: sessions %llu participants %llu in %llu out %llu relayed %llu dropped %llu",
          ull(t.sessions.Get()), ull(t.participants.Get()), ull(t.packets_in.Get()),
          ull(t.packets_out.Get()), ull(t.frames_relayed.Get()), ull(t.Dropped()));
    }
  }
  static unsigned long long ull(std::uint64_t v) { return static_cast<unsigned long long>(v); }
  Counters stats_total;  // Scratch for the stats line (relay 0 only).

  // Once a second: this thread's part of the directory's snapshot (its sessions and load); relay 0
  // also puts the directory's health into the counters. While draining: the move once the
  // directory knows, and (relay 0) the stop once every member has gone or the deadline passed.
  void DirectoryTick(std::uint64_t now) {
    Directory& d = *shared.directory;
    const bool draining = shared.draining.load();
    if (index == 0) {
      counters.directory_up.Set(d.up() ? 1 : 0);
      counters.directory_heartbeats.Set(d.updates());
      counters.directory_errors.Set(d.errors());
    }
    if (now - last_directory_us >= 1'000'000 || (draining && !drain_snapshot_sent)) {
      last_directory_us = now;
      drain_snapshot_sent = draining;
      d.Update(index, [this, draining](DirectorySnapshot& s) {
        s.Clear();
        for (int si = 0; si < sessions.capacity(); ++si) {
          if (!sessions.open(si)) continue;
          s.AddSession(sessions.id(si));
          for (int slot = 0; slot < config.max_participants; ++slot) {
            const int ci = sessions.connection(si, slot);
            if (ci >= 0) s.AddMember(connections[ci].participant_id, connections[ci].role);
          }
        }
        s.load = static_cast<int>(counters.participants.Get());
        s.draining = draining;
      });
    }
    // Sessions of ours the directory gives to another server (a split after a partition from
    // Redis): their members go there too, told by the thread that owns each.
    if (index == 0) {
      d.TakeElsewhere([this, now, draining](std::uint64_t id) {
        const int owner = shared.owners.Owner(id);
        if (owner < 0 || draining) return;
        RelayThread& r = *shared.relays[static_cast<std::size_t>(owner)];
        if (owner == index) return r.MoveElsewhere(id, now);
        asio::post(r.io, [&r, id] { r.MoveElsewhere(id, NowUs()); });
      });
    }
  }

  // Tells the members of session `id` to move: the directory has it on another server.
  void MoveElsewhere(std::uint64_t id, std::uint64_t now) {
    const int si = sessions.Find(id);
    if (si < 0) return;
    for (int slot = 0; slot < config.max_participants; ++slot) {
      const int ci = sessions.connection(si, slot);
      if (ci >= 0) SendDisconnect(connections[ci], protocol::DisconnectReason::kMove, now, 3);
    }
    FlushSends();
    FACECAST_LOG_WARNING("session %s is assigned to another server: told its %d members to move",
                         sessions.label(si).text, sessions.members(si));
  }

  // Draining: once the directory knows (it no longer names us), members are told to move; relay 0
  // stops the server when every thread's members have gone, or at the deadline.
  void DrainTick(std::uint64_t now) {
    if (!drain_told && (!shared.directory || shared.directory->drain_published())) {
      drain_told = true;
      std::uint64_t moved = 0;
      for (Connection& c : connections) {
        if (!c.used) continue;
        SendDisconnect(c, protocol::DisconnectReason::kMove, now, 3);
        ++moved;
      }
      FlushSends();
      FACECAST_LOG_INFO("draining: relay %d told %llu members to move", index, ull(moved));
    }
    if (index != 0) return;
    shared.Total(&stats_total);
    const std::uint64_t left = stats_total.participants.Get();
    if (left == 0 || now >= shared.drain_deadline_us.load()) {
      FACECAST_LOG_INFO("draining: %s", left == 0 ? "every member has gone" : "deadline reached");
      shared.stop_all();
    }
  }
  std::uint64_t last_directory_us = 0;
  bool drain_snapshot_sent = false;  // This thread's snapshot since draining began says so.
  bool drain_told = false;           // Disconnect(move) sent (after the directory knew we drain).

  void StartTimer() {
    timer.expires_after(std::chrono::milliseconds(10));
    timer.async_wait([this](const std::error_code& ec) {
      if (ec || stopping) return;
      Tick();
      StartTimer();
    });
  }

  void Start() {
    WaitForDatagrams();
    StartTimer();
  }
  // Runs this thread's io_context on the calling thread until DoStop().
  void RunHere() {
    // "relay-N" in top -H, perf and gdb.
    const std::string name = "relay-" + std::to_string(index);
    ::pthread_setname_np(::pthread_self(), name.c_str());
    clockid_t id;
    if (::pthread_getcpuclockid(::pthread_self(), &id) == 0) cpu_clock.store(id);
    io.run();
  }
  std::atomic<clockid_t> cpu_clock{-1};  // The CPU-time clock of the thread running it.

  // Tells this thread's members the server is stopping and ends its io_context.
  void DoStop() {
    if (stopping) return;
    const std::uint64_t now = NowUs();
    for (Connection& c : connections) {
      if (!c.used) continue;
      SendDisconnect(c, protocol::DisconnectReason::kServerStopping, now, 3);
      ++told;
    }
    FlushSends();
    stopping = true;
    std::error_code ignored;
    timer.cancel();
    socket.cancel(ignored);
    io.stop();
  }
  std::uint64_t told = 0;  // Members told "server stopping".
};

void Shared::Total(Counters* out) const {
  ClearCounters(out);
  for (const auto& r : relays) AddCounters(r->counters, out);
}

}  // namespace

struct Server::Impl {
  Shared shared;
  asio::io_context setup_io;                  // For the port probe only.
  std::unique_ptr<asio::signal_set> signals;  // On relay 0's io_context.
  std::unique_ptr<MetricsEndpoint> metrics;   // Likewise.
  mutable std::mutex total_mutex;
  mutable Counters total;  // counters(): the sum at the last call.

  Impl(const Config& c, const protocol::Key& key, int threads) : shared(c, key, threads) {}
  RelayThread& first() { return *shared.relays[0]; }

  // SIGTERM with a directory: the relay threads publish "draining" to the directory (which then
  // assigns no new session here), tell their members to move, and relay 0 stops the server once
  // they have gone or after --drain-timeout-ms.
  void BeginDrain() {
    if (shared.draining.load()) return;
    shared.drain_deadline_us.store(NowUs() + std::uint64_t(shared.config.drain_timeout_ms) * 1000);
    shared.draining.store(true);
    FACECAST_LOG_INFO("draining: no new sessions; members move once the directory knows");
  }
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Server::~Server() = default;

int Server::ThreadsFor(const Config& config) {
  if (config.threads > 0) return config.threads;
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1u, std::thread::hardware_concurrency());
}

namespace {

// Binds relay `r`'s socket to `endpoint`; with several threads, all of them into one SO_REUSEPORT
// group (in index order: the group's socket index is the order of binding).
Status BindRelay(RelayThread& r, const asio::ip::udp::endpoint& endpoint, bool reuse_port,
                 const std::string& listen) {
  std::error_code ec;
  r.socket.open(endpoint.protocol(), ec);
  if (!ec && reuse_port) {
    r.socket.set_option(asio::detail::socket_option::boolean<SOL_SOCKET, SO_REUSEPORT>(true), ec);
  }
  if (!ec) r.socket.bind(endpoint, ec);
  if (ec) return Status::Error("listen " + listen + ": " + ec.message());
  r.socket.non_blocking(true, ec);
  r.socket.set_option(asio::socket_base::receive_buffer_size(4 << 20), ec);
  r.socket.set_option(asio::socket_base::send_buffer_size(4 << 20), ec);
  return Status::Ok();
}

}  // namespace

Result<std::unique_ptr<Server>> Server::Create(const Config& config, const protocol::Key& key) {
  std::string why;
  if (!config.IsValid(&why)) return Status::Error("config: " + why);
  if (!protocol::InitCrypto()) return Status::Error("libsodium failed to initialise");
  const int threads = ThreadsFor(config);
  if (!config.IsValidFor(threads, &why)) return Status::Error("config: " + why);
  auto impl = std::make_unique<Impl>(config, key, threads);
  Shared& shared = impl->shared;
  shared.challenge_key = protocol::RandomKey();
  for (int t = 0; t < threads; ++t) {
    shared.relays.push_back(std::make_unique<RelayThread>(shared, t));
    shared.relays.back()->Allocate();
  }
  // Config::IsValid has parsed both addresses already.
  const Endpoint listen = *ParseHostPort(config.listen, PortZero::kAllowed);
  std::error_code ec;
  const asio::ip::address address = asio::ip::make_address(listen.host, ec);
  if (ec) return Status::Error("listen: '" + listen.host + "' is not an IP address");
  asio::ip::udp::endpoint endpoint(address, listen.port);
  if (threads > 1) {
    // A port another process holds must fail as it does with one thread, not silently join (or
    // share) its SO_REUSEPORT group: bind it alone once first (this also picks the free port when
    // the port is 0), then let go and bind the group to it.
    asio::ip::udp::socket probe(impl->setup_io);
    probe.open(endpoint.protocol(), ec);
    if (!ec) probe.bind(endpoint, ec);
    if (ec) return Status::Error("listen " + config.listen + ": " + ec.message());
    endpoint.port(probe.local_endpoint(ec).port());
    probe.close(ec);
  }
  for (int t = 0; t < threads; ++t)
    FACECAST_RETURN_IF_ERROR(BindRelay(*shared.relays[static_cast<std::size_t>(t)], endpoint,
                                       threads > 1, config.listen));
  if (threads > 1) {
    Status s = AttachSteeringFilter(impl->first().socket.native_handle(), threads);
    if (!s.ok())
      return Status::Error("--threads " + std::to_string(threads) + ": " + s.message() +
                           " (the kernel cannot steer sessions; use --threads 1)");
  }
  std::string public_address = config.public_address;
  if (config.agones) {
    Result<std::uint16_t> port = AgonesSdk::PortFromEnvironment();
    if (!port.ok()) return port.status();
    shared.agones = std::make_unique<AgonesSdk>(*port);
    // Under Agones the address players reach is the node's and a port Agones picked.
    if (!config.directory.empty() && public_address.empty()) {
      Result<std::string> a = AgonesSdk::PublicAddress(*port, 10000);
      if (!a.ok()) return a.status();
      public_address = *a;
    }
  }
  if (!config.directory.empty()) {
    DirectoryOptions d;
    d.url = config.directory;
    // Without --public-address: the bound address (so port 0 works), as clients must write it.
    d.public_address =
        public_address.empty()
            ? Endpoint{listen.host, impl->first().socket.local_endpoint(ec).port(), listen.ipv6}
                  .ToString()
            : public_address;
    d.capacity = config.capacity > 0 ? config.capacity : config.max_connections();
    d.heartbeat_ttl_ms = config.directory_ttl_ms;
    FACECAST_RETURN_IF_ERROR(Directory::Validate(d));
    shared.directory = std::make_unique<Directory>(d, shared.sessions_per_thread,
                                                   config.max_participants, threads);
  }
  Impl* m = impl.get();
  m->signals = std::make_unique<asio::signal_set>(m->first().io);
  shared.stop_all = [m] {
    for (auto& r : m->shared.relays) {
      RelayThread* relay = r.get();
      asio::post(relay->io, [m, relay] {
        if (relay->index == 0) {
          std::error_code ignored;
          m->signals->cancel(ignored);
          if (m->metrics) m->metrics->Close();
          // Deregisters: tokens stop naming this server at once.
          if (m->shared.directory) m->shared.directory->Stop();
          if (m->shared.agones) m->shared.agones->Shutdown();
        }
        relay->DoStop();
      });
    }
  };
  if (!config.metrics.empty()) {
    const Endpoint metrics = *ParseHostPort(config.metrics, PortZero::kAllowed);
    m->metrics = std::make_unique<MetricsEndpoint>(m->first().io, [m] {
      Counters sum;
      m->shared.Total(&sum);
      return server::PrometheusText(sum);
    });
    FACECAST_RETURN_IF_ERROR(m->metrics->Open(metrics.host, metrics.port));
  }
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

void Server::Run(bool handle_signals) {
  Impl& m = *impl_;
  if (handle_signals) {
    m.signals->add(SIGINT);
    m.signals->add(SIGTERM);
    m.signals->async_wait([&m](const std::error_code& ec, int signal) {
      if (ec) return;
      if ((m.shared.directory || m.shared.agones) && signal == SIGTERM) {
        FACECAST_LOG_INFO("signal %d: draining (a second signal stops at once)", signal);
        m.BeginDrain();
        m.signals->async_wait([&m](const std::error_code& ec2, int) {
          if (!ec2) m.shared.stop_all();
        });
        return;
      }
      FACECAST_LOG_INFO("signal %d: stopping", signal);
      m.shared.stop_all();
    });
  }
  for (auto& r : m.shared.relays) r->Start();
  if (m.shared.directory) m.shared.directory->Start();
  if (m.shared.agones) m.shared.agones->Start();  // Ready: the sockets are bound, the loops start.
  if (m.metrics && m.metrics->is_open()) m.metrics->Start();
  // One line that says where it listens and with which key, so a "no answer" elsewhere can be
  // checked against it (a token made with another key is answered with nothing).
  FACECAST_LOG_INFO(
      "serving on UDP %s (port %u), metrics %s, key %s (fingerprint %s), %d sessions x %d "
      "participants, %d relay thread%s",
      m.shared.config.listen.c_str(), port(),
      m.shared.config.metrics.empty() ? "off"
                                      : ("http://" + m.shared.config.metrics + "/metrics").c_str(),
      m.shared.config.key_file.c_str(), protocol::KeyFingerprint(m.shared.shared_key).c_str(),
      m.shared.config.max_sessions, m.shared.config.max_participants, m.shared.threads,
      m.shared.threads == 1 ? "" : "s");
  std::vector<std::thread> others;
  for (std::size_t t = 1; t < m.shared.relays.size(); ++t)
    others.emplace_back([r = m.shared.relays[t].get()] { r->RunHere(); });
  m.first().RunHere();
  for (std::thread& t : others) t.join();
  std::uint64_t told = 0;
  for (auto& r : m.shared.relays) told += r->told;
  FACECAST_LOG_INFO("server stopped: told %llu members", static_cast<unsigned long long>(told));
}

void Server::Stop() { impl_->shared.stop_all(); }

std::uint16_t Server::port() const {
  std::error_code ec;
  return impl_->shared.relays[0]->socket.local_endpoint(ec).port();
}

std::uint16_t Server::metrics_port() const { return impl_->metrics ? impl_->metrics->port() : 0; }

int Server::threads() const { return impl_->shared.threads; }

double Server::relay_cpu_seconds() const {
  double total = 0;
  for (const auto& r : impl_->shared.relays) {
    const clockid_t id = r->cpu_clock.load();
    timespec ts{};
    if (id != -1 && ::clock_gettime(id, &ts) == 0)
      total += static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
  }
  return total;
}
int Server::sessions_on(int thread) const { return impl_->shared.owners.sessions_on(thread); }

const Counters& Server::counters() const {
  std::lock_guard lock(impl_->total_mutex);
  impl_->shared.Total(&impl_->total);
  return impl_->total;
}

void Server::InjectForTest(std::span<const std::uint8_t> datagram, std::uint16_t source_port) {
  RelayThread& r = impl_->first();
  const RawAddress from = RawAddress::Loopback4(source_port);
  const std::uint64_t now = NowUs();
  r.batch_recv_us = now;
  r.HandleDatagram(datagram, false, from, now);
  r.FlushDirty(now);
  r.FlushSends();
}
std::string Server::PrometheusText() const {
  Counters sum;
  impl_->shared.Total(&sum);
  return server::PrometheusText(sum);
}

}  // namespace facecast::server
