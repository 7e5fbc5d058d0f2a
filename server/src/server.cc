#include "facecast/server/server.h"

#include <netinet/in.h>
#include <sys/socket.h>

#include <asio.hpp>
#include <chrono>
#include <cstring>
#include <vector>

#include "facecast/protocol/rate_limiter.h"
#include "facecast/protocol/replay_window.h"
#include "facecast/shared/log.h"

namespace facecast::server {

using protocol::DropReason;
using protocol::PacketType;

std::uint64_t Counters::Dropped() const {
  std::uint64_t total = 0;
  for (const Counter& c : drops) total += c.Get();
  return total;
}

namespace {

std::uint64_t NowUs() {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                        std::chrono::steady_clock::now().time_since_epoch())
                                        .count());
}

struct RawAddress {
  sockaddr_storage storage{};
  socklen_t length = 0;

  bool operator==(const RawAddress& o) const {
    if (storage.ss_family != o.storage.ss_family) return false;
    if (storage.ss_family == AF_INET) {
      const auto* a = reinterpret_cast<const sockaddr_in*>(&storage);
      const auto* b = reinterpret_cast<const sockaddr_in*>(&o.storage);
      return a->sin_port == b->sin_port && a->sin_addr.s_addr == b->sin_addr.s_addr;
    }
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&storage);
    const auto* b = reinterpret_cast<const sockaddr_in6*>(&o.storage);
    return a->sin6_port == b->sin6_port &&
           std::memcmp(&a->sin6_addr, &b->sin6_addr, sizeof a->sin6_addr) == 0;
  }
  protocol::AddressBytes Bytes() const {
    if (storage.ss_family == AF_INET) {
      const auto* a = reinterpret_cast<const sockaddr_in*>(&storage);
      return protocol::MakeAddressBytes(
          std::span(reinterpret_cast<const std::uint8_t*>(&a->sin_addr), 4), true,
          ntohs(a->sin_port));
    }
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&storage);
    return protocol::MakeAddressBytes(
        std::span(reinterpret_cast<const std::uint8_t*>(&a->sin6_addr), 16), false,
        ntohs(a->sin6_port));
  }
};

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
  // Reliable control queue: a ring of unacked messages; entry k has id queue_first_id + k.
  protocol::RosterMessage* queue = nullptr;
  int queue_head = 0, queue_count = 0;
  std::uint16_t queue_first_id = 0;
};

struct Session {
  bool used = false;
  std::uint64_t id = 0;
  int members = 0;
  std::int32_t* slots = nullptr;  // max_participants entries: connection index or -1.
};

}  // namespace

struct Server::Impl {
  Config config;
  protocol::Key shared_key{};
  protocol::Key challenge_key{};
  asio::io_context io{1};
  asio::ip::udp::socket socket{io};
  asio::steady_timer timer{io};
  asio::signal_set signals{io};
  asio::ip::tcp::acceptor metrics_acceptor{io};
  bool stopping = false;
  Counters counters;
  RateLimitedLog drop_log{5, std::chrono::seconds(10)};
  std::uint64_t last_stats_us = 0;

  protocol::SourceRateLimiter source_limiter;
  protocol::SourceRateLimiter handshake_limiter;

  std::vector<Connection> connections;
  std::vector<std::uint16_t> free_connections;
  std::vector<Session> sessions;
  std::vector<std::int32_t> slot_storage;
  std::vector<protocol::RosterMessage> queue_storage;
  std::vector<std::uint16_t> dirty;

  // Receive batch.
  int batch = 0;
  std::vector<std::array<std::uint8_t, protocol::kMaxDatagramBytes + 1>> recv_buffers;
  std::vector<RawAddress> recv_addresses;
  std::vector<iovec> recv_iov;
  std::vector<mmsghdr> recv_msgs;
  // Send batch.
  std::vector<std::array<std::uint8_t, protocol::kMaxDatagramBytes>> send_buffers;
  std::vector<RawAddress> send_addresses;
  std::vector<iovec> send_iov;
  std::vector<mmsghdr> send_msgs;
  int send_count = 0;
  std::uint64_t batch_recv_us = 0;
  std::uint64_t pending_latency_frames = 0;
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> plain{};
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> control_plain{};  // Plaintexts we write.
  protocol::PlaintextCodec codec;  // Reused protobuf messages: no allocation once warm.
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> relay_plain{};

  explicit Impl(const Config& c, const protocol::Key& key)
      : config(c),
        shared_key(key),
        source_limiter(c.rate_buckets, c.source_rate, c.source_burst, RandomU64()),
        handshake_limiter(c.rate_buckets, c.handshake_rate, c.handshake_burst, RandomU64()) {}

  static std::uint64_t RandomU64() {
    std::uint8_t b[8];
    protocol::RandomBytes(b);
    return protocol::GetU64(b);
  }

  void Allocate() {
    const int n = config.max_connections();
    connections.resize(n);
    queue_storage.resize(static_cast<std::size_t>(n) * config.control_queue);
    for (int i = 0; i < n; ++i)
      connections[i].queue = &queue_storage[static_cast<std::size_t>(i) * config.control_queue];
    free_connections.reserve(n);
    for (int i = n - 1; i >= 0; --i) free_connections.push_back(static_cast<std::uint16_t>(i));
    dirty.reserve(n);
    sessions.resize(config.max_sessions);
    slot_storage.assign(static_cast<std::size_t>(config.max_sessions) * config.max_participants,
                        -1);
    for (int s = 0; s < config.max_sessions; ++s) {
      sessions[s].slots = &slot_storage[static_cast<std::size_t>(s) * config.max_participants];
    }
    batch = config.recv_batch;
    recv_buffers.resize(batch);
    recv_addresses.resize(batch);
    recv_iov.resize(batch);
    recv_msgs.resize(batch);
    // A received batch can fan out to every other member of a session, plus control and handshakes.
    const int send_capacity = batch * (config.max_participants + 2) + 64;
    send_buffers.resize(send_capacity);
    send_addresses.resize(send_capacity);
    send_iov.resize(send_capacity);
    send_msgs.resize(send_capacity);
  }

  // --- sending
  // --------------------------------------------------------------------------------------
  std::span<std::uint8_t> BeginSend() {
    if (send_count == static_cast<int>(send_buffers.size())) FlushSends();
    return send_buffers[send_count];
  }
  void CommitSend(const RawAddress& to, std::size_t size) {
    send_addresses[send_count] = to;
    send_iov[send_count] = {send_buffers[send_count].data(), size};
    ++send_count;
  }
  void FlushSends() {
    const int fd = socket.native_handle();
    int sent = 0;
    while (sent < send_count) {
      for (int i = sent; i < send_count; ++i) {
        mmsghdr& m = send_msgs[i];
        m.msg_hdr = {};
        m.msg_hdr.msg_name = &send_addresses[i].storage;
        m.msg_hdr.msg_namelen = send_addresses[i].length;
        m.msg_hdr.msg_iov = &send_iov[i];
        m.msg_hdr.msg_iovlen = 1;
        m.msg_len = 0;
      }
      const int r = ::sendmmsg(fd, &send_msgs[sent], static_cast<unsigned>(send_count - sent), 0);
      if (r <= 0) {
        // Would block or an error for the first datagram: drop that one and go on with the rest.
        counters.drops[static_cast<int>(DropReason::kSendFailed)].Add();
        ++sent;
        continue;
      }
      for (int i = sent; i < sent + r; ++i) {
        counters.packets_out.Add();
        counters.bytes_out.Add(send_iov[i].iov_len);
      }
      sent += r;
    }
    send_count = 0;
    if (pending_latency_frames > 0) {
      const std::uint64_t latency = NowUs() - batch_recv_us;
      std::size_t bucket = 0;
      while (bucket < Counters::kLatencyBoundsUs.size() &&
             latency > Counters::kLatencyBoundsUs[bucket])
        ++bucket;
      counters.relay_latency[bucket].Add(pending_latency_frames);
      counters.relay_latency_sum_us.Add(latency * pending_latency_frames);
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
    w.connection_id = static_cast<std::uint16_t>(&c - connections.data());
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
    if (c.queue_count == config.control_queue) {
      c.overflowed = true;
      return;
    }
    c.queue[(c.queue_head + c.queue_count) % config.control_queue] = m;
    ++c.queue_count;
    if (!c.dirty) {
      c.dirty = true;
      dirty.push_back(static_cast<std::uint16_t>(&c - connections.data()));
    }
  }
  void SendControl(Connection& c, std::uint64_t now) {
    if (c.queue_count == 0) return;
    const int n = std::min(c.queue_count, protocol::kMaxControlMessagesPerPacket);
    protocol::RosterMessage messages[protocol::kMaxControlMessagesPerPacket];
    for (int i = 0; i < n; ++i) messages[i] = c.queue[(c.queue_head + i) % config.control_queue];
    const std::size_t size =
        codec.WriteControl(c.queue_first_id, std::span(messages, n), control_plain);
    SendEncrypted(c, PacketType::kControl, std::span(control_plain.data(), size), now);
    c.last_control_send_us = now;
    counters.control_sent.Add();
  }
  void FlushDirty(std::uint64_t now) {
    for (std::uint16_t index : dirty) {
      Connection& c = connections[index];
      c.dirty = false;
      if (c.used) SendControl(c, now);
    }
    dirty.clear();
  }
  void Ack(Connection& c, std::uint16_t next_expected) {
    const int acked = static_cast<std::uint16_t>(next_expected - c.queue_first_id);
    if (acked == 0 || acked > c.queue_count) return;  // Nothing new, or bogus.
    c.queue_head = (c.queue_head + acked) % config.control_queue;
    c.queue_count -= acked;
    c.queue_first_id = static_cast<std::uint16_t>(c.queue_first_id + acked);
  }
  void Broadcast(Session& s, const protocol::RosterMessage& m, int except) {
    for (int slot = 0; slot < config.max_participants; ++slot) {
      const int ci = s.slots[slot];
      if (ci >= 0 && ci != except) QueueControl(connections[ci], m);
    }
  }

  // --- sessions and connections
  // ---------------------------------------------------------------------
  int FindSession(std::uint64_t id) const {
    for (int i = 0; i < config.max_sessions; ++i) {
      if (sessions[i].used && sessions[i].id == id) return i;
    }
    return -1;
  }
  int FreeSession() const {
    for (int i = 0; i < config.max_sessions; ++i) {
      if (!sessions[i].used) return i;
    }
    return -1;
  }
  int FindMember(const Session& s, std::uint32_t participant) const {
    for (int slot = 0; slot < config.max_participants; ++slot) {
      const int ci = s.slots[slot];
      if (ci >= 0 && connections[ci].participant_id == participant) return ci;
    }
    return -1;
  }
  int FreeSlot(const Session& s) const {
    for (int slot = 0; slot < config.max_participants; ++slot) {
      if (s.slots[slot] < 0) return slot;
    }
    return -1;
  }
  void UpdateGauges() {
    int n_sessions = 0;
    for (const Session& s : sessions) n_sessions += s.used;
    counters.sessions.Set(n_sessions);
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
    c.queue_head = c.queue_count = 0;
    c.queue_first_id = 0;
  }

  void QueueSnapshot(Connection& c) {
    const Session& s = sessions[c.session];
    for (int slot = 0; slot < config.max_participants; ++slot) {
      const int ci = s.slots[slot];
      if (ci < 0) continue;
      const Connection& m = connections[ci];
      QueueControl(c, {protocol::RosterKind::kJoin, m.slot, m.role, m.participant_id});
    }
  }

  void RemoveConnection(Connection& c, protocol::RosterKind kind, std::uint64_t now) {
    Session& s = sessions[c.session];
    s.slots[c.slot] = -1;
    --s.members;
    c.used = false;
    free_connections.push_back(static_cast<std::uint16_t>(&c - connections.data()));
    const protocol::RosterMessage m{kind, c.slot, c.role, c.participant_id};
    Broadcast(s, m, -1);
    if (s.members == 0) s.used = false;
    UpdateGauges();
    FACECAST_LOG_INFO("participant %u %s (session %016llx, %d left)", c.participant_id,
                      kind == protocol::RosterKind::kTimeout ? "timed out" : "left",
                      static_cast<unsigned long long>(s.id), s.members);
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

  void HandleRequest(std::span<const std::uint8_t> d, const RawAddress& from,
                     const protocol::AddressBytes& ab, std::uint64_t now) {
    if (!handshake_limiter.Allow(ab.data(), ab.size(), now))
      return Drop(DropReason::kRateLimited, from);
    protocol::ConnectionRequest req;
    DropReason r = protocol::ReadConnectionRequest(d, &req);
    if (r != DropReason::kNone) return Drop(r, from);
    protocol::PrivateToken token;
    r = protocol::OpenPrivateToken(req.sealed_token, req.expire_unix_s, req.token_nonce, shared_key,
                                   &token);
    if (r != DropReason::kNone) return Drop(r, from);
    if (req.expire_unix_s <= protocol::UnixNowSeconds()) {
      Drop(DropReason::kTokenExpired, from);
      return SendDenied(protocol::DenyReason::kTokenExpired, token.server_to_client_key, from);
    }
    const int si = FindSession(token.session_id);
    if (si >= 0) {
      if (FindMember(sessions[si], token.participant_id) < 0 &&
          sessions[si].members >= config.max_participants) {
        Drop(DropReason::kServerFull, from);
        return SendDenied(protocol::DenyReason::kSessionFull, token.server_to_client_key, from);
      }
    } else if (FreeSession() < 0 || free_connections.empty()) {
      Drop(DropReason::kServerFull, from);
      return SendDenied(protocol::DenyReason::kServerFull, token.server_to_client_key, from);
    }
    protocol::ChallengeToken ct{token, req.expire_unix_s, now, req.client_salt};
    protocol::ChallengeNonce nonce;
    protocol::RandomBytes(nonce);
    auto buf = BeginSend();
    CommitSend(from, protocol::WriteChallenge(ct, nonce, challenge_key, ab, buf));
    counters.challenges_sent.Add();
  }

  void HandleResponse(std::span<const std::uint8_t> d, const RawAddress& from,
                      const protocol::AddressBytes& ab, std::uint64_t now) {
    if (!handshake_limiter.Allow(ab.data(), ab.size(), now))
      return Drop(DropReason::kRateLimited, from);
    protocol::ChallengeNonce nonce;
    std::array<std::uint8_t, protocol::kSealedChallengeBytes> sealed;
    DropReason r = protocol::ReadChallengeBytes(d, PacketType::kChallengeResponse, &nonce, &sealed);
    if (r != DropReason::kNone) return Drop(r, from);
    protocol::ChallengeToken ct;
    if (!protocol::Ok(protocol::OpenChallenge(nonce, sealed, challenge_key, ab, &ct)) ||
        ct.issued_us > now || now - ct.issued_us > std::uint64_t(config.challenge_ttl_ms) * 1000) {
      return Drop(DropReason::kChallengeInvalid, from);
    }
    if (ct.token_expire_unix_s <= protocol::UnixNowSeconds()) {
      Drop(DropReason::kTokenExpired, from);
      return SendDenied(protocol::DenyReason::kTokenExpired, ct.token.server_to_client_key, from);
    }
    int si = FindSession(ct.token.session_id);
    if (si < 0) {
      si = FreeSession();
      if (si < 0 || free_connections.empty()) {
        Drop(DropReason::kServerFull, from);
        return SendDenied(protocol::DenyReason::kServerFull, ct.token.server_to_client_key, from);
      }
      Session& fresh = sessions[si];
      fresh.used = true;
      fresh.id = ct.token.session_id;
      fresh.members = 0;
      std::fill(fresh.slots, fresh.slots + config.max_participants, -1);
    }
    Session& s = sessions[si];
    const int existing = FindMember(s, ct.token.participant_id);
    if (existing >= 0) {
      Connection& c = connections[existing];
      if (c.handshake_nonce == nonce) return SendWelcome(c, now);  // A repeated response.
      // The same participant again (its client restarted or it lost the Welcome): new keys, same
      // slot.
      if (!(c.address == from)) SendDisconnect(c, protocol::DisconnectReason::kReplaced, now, 1);
      InitConnection(c, si, c.slot, ct, nonce, from, now);
      counters.connections_replaced.Add();
      SendWelcome(c, now);
      QueueSnapshot(c);
      return;
    }
    const int slot = FreeSlot(s);
    if (slot < 0 || free_connections.empty()) {
      if (s.members == 0) s.used = false;
      Drop(DropReason::kServerFull, from);
      return SendDenied(
          slot < 0 ? protocol::DenyReason::kSessionFull : protocol::DenyReason::kServerFull,
          ct.token.server_to_client_key, from);
    }
    const std::uint16_t ci = free_connections.back();
    free_connections.pop_back();
    Connection& c = connections[ci];
    InitConnection(c, si, slot, ct, nonce, from, now);
    s.slots[slot] = ci;
    ++s.members;
    counters.connections_accepted.Add();
    UpdateGauges();
    SendWelcome(c, now);
    Broadcast(s, {protocol::RosterKind::kJoin, c.slot, c.role, c.participant_id}, ci);
    QueueSnapshot(c);
    FACECAST_LOG_INFO("participant %u joined session %016llx as %s (slot %d, %d members)",
                      c.participant_id, static_cast<unsigned long long>(s.id),
                      std::string(protocol::ToString(c.role)).c_str(), slot, s.members);
  }

  void HandleEncrypted(std::span<const std::uint8_t> d, const protocol::Header& h,
                       const RawAddress& from, std::uint64_t now) {
    if (h.connection_id >= connections.size() || !connections[h.connection_id].used) {
      return Drop(DropReason::kUnknownConnection, from);
    }
    Connection& c = connections[h.connection_id];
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
    const Session& s = sessions[from_conn.session];
    const int self = static_cast<int>(&from_conn - connections.data());
    for (int slot = 0; slot < config.max_participants; ++slot) {
      const int ci = s.slots[slot];
      if (ci < 0 || ci == self) continue;
      SendEncrypted(connections[ci], PacketType::kFrame, out, now);
      counters.frames_relayed.Add();
      ++pending_latency_frames;
    }
  }

  void Drain() {
    const int fd = socket.native_handle();
    for (int round = 0; round < 16; ++round) {
      for (int i = 0; i < batch; ++i) {
        recv_iov[i] = {recv_buffers[i].data(), recv_buffers[i].size()};
        mmsghdr& m = recv_msgs[i];
        m.msg_hdr = {};
        m.msg_hdr.msg_name = &recv_addresses[i].storage;
        m.msg_hdr.msg_namelen = sizeof(sockaddr_storage);
        m.msg_hdr.msg_iov = &recv_iov[i];
        m.msg_hdr.msg_iovlen = 1;
        m.msg_len = 0;
      }
      const int n =
          ::recvmmsg(fd, recv_msgs.data(), static_cast<unsigned>(batch), MSG_DONTWAIT, nullptr);
      if (n <= 0) break;
      const std::uint64_t now = NowUs();
      batch_recv_us = now;
      for (int i = 0; i < n; ++i) {
        recv_addresses[i].length = recv_msgs[i].msg_hdr.msg_namelen;
        const bool truncated = (recv_msgs[i].msg_hdr.msg_flags & MSG_TRUNC) != 0;
        HandleDatagram(std::span<const std::uint8_t>(recv_buffers[i].data(), recv_msgs[i].msg_len),
                       truncated, recv_addresses[i], now);
      }
      FlushDirty(now);
      FlushSends();
      if (n < batch) break;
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
      if (c.queue_count > 0 &&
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
    if (config.stats_interval_s > 0 &&
        now - last_stats_us >= std::uint64_t(config.stats_interval_s) * 1'000'000) {
      last_stats_us = now;
      FACECAST_LOG_INFO(
          "stats: sessions %llu participants %llu in %llu out %llu relayed %llu dropped %llu",
          ull(counters.sessions.Get()), ull(counters.participants.Get()),
          ull(counters.packets_in.Get()), ull(counters.packets_out.Get()),
          ull(counters.frames_relayed.Get()), ull(counters.Dropped()));
    }
  }
  static unsigned long long ull(std::uint64_t v) { return static_cast<unsigned long long>(v); }

  void StartTimer() {
    timer.expires_after(std::chrono::milliseconds(10));
    timer.async_wait([this](const std::error_code& ec) {
      if (ec || stopping) return;
      Tick();
      StartTimer();
    });
  }

  // --- metrics over HTTP
  // ----------------------------------------------------------------------------
  struct HttpClient {
    explicit HttpClient(asio::io_context& io) : socket(io) {}
    asio::ip::tcp::socket socket;
    std::array<char, 2048> request{};
    std::string response;
  };
  void AcceptMetrics() {
    auto client = std::make_shared<HttpClient>(io);
    metrics_acceptor.async_accept(client->socket, [this, client](const std::error_code& ec) {
      if (stopping || ec == asio::error::operation_aborted) return;
      if (ec) {
        AcceptMetrics();  // A failed accept (e.g. out of descriptors) must not end the service.
        return;
      }
      client->socket.async_read_some(
          asio::buffer(client->request), [this, client](const std::error_code& rec, std::size_t) {
            if (rec) return;
            const std::string body = PrometheusText();
            client->response =
                "HTTP/1.0 200 OK\r\nContent-Type: text/plain; version=0.0.4\r\nContent-Length: " +
                std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body;
            asio::async_write(client->socket, asio::buffer(client->response),
                              [client](const std::error_code&, std::size_t) {
                                std::error_code ignored;
                                client->socket.shutdown(asio::ip::tcp::socket::shutdown_both,
                                                        ignored);
                              });
          });
      AcceptMetrics();
    });
  }

  std::string PrometheusText() const {
    std::string t;
    auto line = [&t](const char* name, const char* type, const char* help, std::uint64_t v) {
      t += std::string("# HELP ") + name + " " + help + "\n# TYPE " + name + " " + type + "\n" +
           name + " " + std::to_string(v) + "\n";
    };
    const Counters& c = counters;
    line("facecast_packets_in_total", "counter", "Datagrams received.", c.packets_in.Get());
    line("facecast_bytes_in_total", "counter", "Bytes received in datagrams.", c.bytes_in.Get());
    line("facecast_packets_out_total", "counter", "Datagrams sent.", c.packets_out.Get());
    line("facecast_bytes_out_total", "counter", "Bytes sent in datagrams.", c.bytes_out.Get());
    t += "# HELP facecast_dropped_total Datagrams dropped, by reason.\n# TYPE "
         "facecast_dropped_total counter\n";
    for (int r = 1; r < protocol::kDropReasonCount; ++r) {
      t += std::string("facecast_dropped_total{reason=\"") +
           protocol::ToString(static_cast<DropReason>(r)) + "\"} " +
           std::to_string(c.drops[r].Get()) + "\n";
    }
    line("facecast_frames_received_total", "counter", "Frames received from publishers.",
         c.frames_received.Get());
    line("facecast_frames_relayed_total", "counter", "Frame copies sent to session members.",
         c.frames_relayed.Get());
    line("facecast_challenges_sent_total", "counter", "Challenges sent.", c.challenges_sent.Get());
    line("facecast_denied_sent_total", "counter", "Denied packets sent.", c.denied_sent.Get());
    line("facecast_connections_accepted_total", "counter", "Members that joined.",
         c.connections_accepted.Get());
    line("facecast_connections_replaced_total", "counter", "Members that reconnected in place.",
         c.connections_replaced.Get());
    line("facecast_disconnects_total", "counter", "Members that left.", c.disconnects.Get());
    line("facecast_timeouts_total", "counter", "Members that timed out.", c.timeouts.Get());
    line("facecast_address_changes_total", "counter", "Members whose address changed.",
         c.address_changes.Get());
    line("facecast_control_sent_total", "counter", "Control packets sent.", c.control_sent.Get());
    line("facecast_control_retransmits_total", "counter", "Control packets sent again.",
         c.control_retransmits.Get());
    line("facecast_sessions", "gauge", "Sessions now.", c.sessions.Get());
    line("facecast_participants", "gauge", "Members now.", c.participants.Get());
    t += "# HELP facecast_relay_latency_us Receive-to-send time of relayed frames.\n"
         "# TYPE facecast_relay_latency_us histogram\n";
    std::uint64_t cumulative = 0;
    for (std::size_t b = 0; b < c.relay_latency.size(); ++b) {
      cumulative += c.relay_latency[b].Get();
      const std::string le = b < Counters::kLatencyBoundsUs.size()
                                 ? std::to_string(Counters::kLatencyBoundsUs[b])
                                 : "+Inf";
      t += "facecast_relay_latency_us_bucket{le=\"" + le + "\"} " + std::to_string(cumulative) +
           "\n";
    }
    t += "facecast_relay_latency_us_sum " + std::to_string(c.relay_latency_sum_us.Get()) + "\n";
    t += "facecast_relay_latency_us_count " + std::to_string(cumulative) + "\n";
    return t;
  }

  void DoStop() {
    if (stopping) return;
    const std::uint64_t now = NowUs();
    for (Connection& c : connections) {
      if (c.used) SendDisconnect(c, protocol::DisconnectReason::kServerStopping, now, 3);
    }
    FlushSends();
    stopping = true;
    std::error_code ignored;
    timer.cancel();
    signals.cancel(ignored);
    socket.cancel(ignored);
    metrics_acceptor.close(ignored);
    io.stop();
    FACECAST_LOG_INFO("server stopped: told %llu members", ull(counters.participants.Get()));
  }
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Server::~Server() = default;

Result<std::unique_ptr<Server>> Server::Create(const Config& config, const protocol::Key& key) {
  std::string why;
  if (!config.IsValid(&why)) return Status::Error("config: " + why);
  if (!protocol::InitCrypto()) return Status::Error("libsodium failed to initialise");
  auto impl = std::make_unique<Impl>(config, key);
  impl->challenge_key = protocol::RandomKey();
  impl->Allocate();
  std::string host;
  std::uint16_t port = 0;
  ParseHostPort(config.listen, &host, &port);
  std::error_code ec;
  const asio::ip::address address = asio::ip::make_address(host, ec);
  if (ec) return Status::Error("listen: '" + host + "' is not an IP address");
  const asio::ip::udp::endpoint endpoint(address, port);
  impl->socket.open(endpoint.protocol(), ec);
  if (!ec) impl->socket.bind(endpoint, ec);
  if (ec) return Status::Error("listen " + config.listen + ": " + ec.message());
  impl->socket.non_blocking(true, ec);
  impl->socket.set_option(asio::socket_base::receive_buffer_size(4 << 20), ec);
  impl->socket.set_option(asio::socket_base::send_buffer_size(4 << 20), ec);
  if (!config.metrics.empty()) {
    ParseHostPort(config.metrics, &host, &port);
    const asio::ip::address maddr = asio::ip::make_address(host, ec);
    if (ec) return Status::Error("metrics: '" + host + "' is not an IP address");
    const asio::ip::tcp::endpoint mep(maddr, port);
    impl->metrics_acceptor.open(mep.protocol(), ec);
    if (!ec) impl->metrics_acceptor.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) impl->metrics_acceptor.bind(mep, ec);
    if (!ec) impl->metrics_acceptor.listen(16, ec);
    if (ec) return Status::Error("metrics " + config.metrics + ": " + ec.message());
  }
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

void Server::Run(bool handle_signals) {
  Impl& m = *impl_;
  if (handle_signals) {
    m.signals.add(SIGINT);
    m.signals.add(SIGTERM);
    m.signals.async_wait([&m](const std::error_code& ec, int signal) {
      if (ec) return;
      FACECAST_LOG_INFO("signal %d: stopping", signal);
      m.DoStop();
    });
  }
  m.WaitForDatagrams();
  m.StartTimer();
  if (m.metrics_acceptor.is_open()) m.AcceptMetrics();
  FACECAST_LOG_INFO("serving on UDP port %u (%d sessions x %d participants)", port(),
                    m.config.max_sessions, m.config.max_participants);
  m.io.run();
}

void Server::Stop() {
  asio::post(impl_->io, [this] { impl_->DoStop(); });
}

std::uint16_t Server::port() const {
  std::error_code ec;
  return impl_->socket.local_endpoint(ec).port();
}

std::uint16_t Server::metrics_port() const {
  std::error_code ec;
  return impl_->metrics_acceptor.is_open() ? impl_->metrics_acceptor.local_endpoint(ec).port() : 0;
}

const Counters& Server::counters() const { return impl_->counters; }

void Server::InjectForTest(std::span<const std::uint8_t> datagram, std::uint16_t source_port) {
  RawAddress from;
  auto* a = reinterpret_cast<sockaddr_in*>(&from.storage);
  a->sin_family = AF_INET;
  a->sin_port = htons(source_port);
  a->sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  from.length = sizeof(sockaddr_in);
  const std::uint64_t now = NowUs();
  impl_->batch_recv_us = now;
  impl_->HandleDatagram(datagram, false, from, now);
  impl_->FlushDirty(now);
  impl_->FlushSends();
}
std::string Server::PrometheusText() const { return impl_->PrometheusText(); }

}  // namespace facecast::server
