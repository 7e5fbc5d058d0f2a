#include "handshake.h"

#include <array>
#include <cstdio>
#include <string>
#include <utility>

#include "facecast/shared/log.h"

namespace facecast::server {

using protocol::DropReason;
using protocol::PacketType;

namespace {

// " (N similar lines suppressed)" when some were, else "".
std::array<char, 64> SuppressedNote(std::uint64_t suppressed) {
  std::array<char, 64> note{};
  if (suppressed > 0)
    std::snprintf(note.data(), note.size(), " (%llu similar lines suppressed)",
                  static_cast<unsigned long long>(suppressed));
  return note;
}

}  // namespace

Handshake::Handshake(RelayState& state, Members& members, ControlSender& control, Outbox& outbox,
                     SessionDirectory& owners, const HandshakeKeys& keys,
                     const std::atomic<bool>& draining, ForwardFn forward)
    : state_(state),
      members_(members),
      control_(control),
      outbox_(outbox),
      owners_(owners),
      keys_(keys),
      draining_(draining),
      forward_(std::move(forward)),
      handshake_limiter_(state.config.rate_buckets, state.config.handshake_rate,
                         state.config.handshake_burst, RandomU64()) {}

std::uint64_t Handshake::RandomU64() {
  std::uint8_t b[8];
  protocol::RandomBytes(b);
  return protocol::GetU64(b);
}

// Hands a verified handshake to the relay thread that owns (or will own) its session.
void Handshake::Forward(int owner, Handoff h) {
  ++h.hops;
  forward_(owner, h);
}

void Handshake::Receive(const Handoff& h, std::uint64_t now) {
  if (h.response) {
    Admit(h, now);
  } else {
    Offer(h, now);
  }
}

void Handshake::HandleRequest(std::span<const std::uint8_t> d, const RawAddress& from,
                              const protocol::AddressBytes& ab, std::uint64_t now) {
  if (!handshake_limiter_.Allow(ab.data(), ab.size(), now))
    return state_.Drop(DropReason::kRateLimited, from);
  Handoff h;
  h.from = from;
  DropReason r = protocol::ReadConnectionRequest(d, &h.request);
  if (r != DropReason::kNone) return state_.Drop(r, from);
  r = protocol::OpenPrivateToken(h.request.sealed_token, h.request.expire_unix_s,
                                 h.request.token_nonce, keys_.shared_key, &h.token);
  if (r != DropReason::kNone) return state_.Drop(r, from);
  Offer(h, now);
}

// A verified connect request: a Challenge, or Denied when its session (or the server) is full.
// Asked of the session's owner, which alone knows how full the session is.
void Handshake::Offer(const Handoff& h, std::uint64_t now) {
  const protocol::PrivateToken& token = h.token;
  if (h.request.expire_unix_s <= protocol::UnixNowSeconds()) {
    state_.Drop(DropReason::kTokenExpired, h.from);
    return outbox_.SendDenied(protocol::DenyReason::kTokenExpired, token.server_to_client_key,
                              h.from);
  }
  if (draining_.load()) {  // Not even members coming back: they were told to move.
    state_.Drop(DropReason::kServerFull, h.from);
    return outbox_.SendDenied(protocol::DenyReason::kServerFull, token.server_to_client_key,
                              h.from);
  }
  const int owner = owners_.Owner(token.session_id);
  if (owner >= 0 && owner != state_.index && h.hops == 0) return Forward(owner, h);
  const int si = owner == state_.index ? state_.sessions.Find(token.session_id) : -1;
  if (si >= 0) {
    if (state_.sessions.FindMember(si, token.participant_id) < 0 &&
        state_.sessions.members(si) >= state_.config.max_participants) {
      state_.Drop(DropReason::kServerFull, h.from);
      return outbox_.SendDenied(protocol::DenyReason::kSessionFull, token.server_to_client_key,
                                h.from);
    }
  } else if (owner < 0 && !owners_.HasRoom()) {
    state_.Drop(DropReason::kServerFull, h.from);
    return outbox_.SendDenied(protocol::DenyReason::kServerFull, token.server_to_client_key,
                              h.from);
  }
  const protocol::ChallengeToken ct{token, h.request.expire_unix_s, now, h.request.client_salt};
  outbox_.SendChallenge(ct, keys_.challenge_key, h.from);
}

void Handshake::HandleResponse(std::span<const std::uint8_t> d, const RawAddress& from,
                               const protocol::AddressBytes& ab, std::uint64_t now) {
  if (!handshake_limiter_.Allow(ab.data(), ab.size(), now))
    return state_.Drop(DropReason::kRateLimited, from);
  Handoff h;
  h.response = true;
  h.from = from;
  protocol::SealedChallenge sealed;
  DropReason r = protocol::ReadChallengeBytes(d, PacketType::kChallengeResponse, &h.nonce, &sealed);
  if (r != DropReason::kNone) return state_.Drop(r, from);
  protocol::ChallengeToken& ct = h.challenge;
  if (!protocol::Ok(protocol::OpenChallenge(h.nonce, sealed, keys_.challenge_key, ab, &ct)) ||
      ct.issued_us > now ||
      now - ct.issued_us > std::uint64_t(state_.config.challenge_ttl_ms) * 1000) {
    return state_.Drop(DropReason::kChallengeInvalid, from);
  }
  if (ct.token_expire_unix_s <= protocol::UnixNowSeconds()) {
    state_.Drop(DropReason::kTokenExpired, from);
    return outbox_.SendDenied(protocol::DenyReason::kTokenExpired, ct.token.server_to_client_key,
                              from);
  }
  Admit(h, now);
}

// A verified challenge response: the member joins (or rejoins) its session on the thread that
// owns it, placing the session on the least loaded thread when it is new.
void Handshake::Admit(const Handoff& h, std::uint64_t now) {
  const protocol::ChallengeToken& ct = h.challenge;
  const RawAddress& from = h.from;
  SessionTable& sessions = state_.sessions;
  Counters& counters = state_.counters;
  // A draining server keeps its sessions until their members have moved, but opens no new one.
  if (draining_.load() && owners_.Owner(ct.token.session_id) < 0) {
    state_.Drop(DropReason::kServerFull, from);
    return outbox_.SendDenied(protocol::DenyReason::kServerFull, ct.token.server_to_client_key,
                              from);
  }
  const int owner = owners_.Place(ct.token.session_id);
  if (owner < 0) {
    state_.Drop(DropReason::kServerFull, from);
    return outbox_.SendDenied(protocol::DenyReason::kServerFull, ct.token.server_to_client_key,
                              from);
  }
  if (owner != state_.index) {
    // The owner changed under a hand-off only if the session closed and reopened meanwhile.
    if (h.hops < 3) return Forward(owner, h);
    return state_.Drop(DropReason::kUnexpected, from);
  }
  int si = sessions.Find(ct.token.session_id);
  if (si < 0) si = sessions.Open(ct.token.session_id, ct.token.session_name);
  if (si >= 0) sessions.LearnName(si, ct.token.session_name);
  if (si < 0) {
    owners_.Release(ct.token.session_id, state_.index);
    state_.Drop(DropReason::kServerFull, from);
    return outbox_.SendDenied(protocol::DenyReason::kServerFull, ct.token.server_to_client_key,
                              from);
  }
  const protocol::ChallengeNonce& nonce = h.nonce;
  const int existing = sessions.FindMember(si, ct.token.participant_id);
  if (existing >= 0) {
    Connection& c = state_.connections[existing];
    if (c.handshake_nonce == nonce) return SendWelcome(c, now);  // A repeated response.
    // The same participant again (its client restarted or it lost the Welcome): new keys, same
    // slot.
    if (!(c.address == from))
      outbox_.SendDisconnect(c, protocol::DisconnectReason::kReplaced, now, 1);
    members_.InitConnection(c, si, c.slot, ct, nonce, from, now);
    counters.connections_replaced.Add();
    if (std::uint64_t suppressed = 0; replace_log_.Allow(&suppressed)) {
      FACECAST_LOG_INFO("participant %u of session %s replaced by a new connection (slot %d)%s",
                        c.participant_id, sessions.label(si).text, c.slot,
                        SuppressedNote(suppressed).data());
    }
    SendWelcome(c, now);
    control_.QueueSnapshot(c);
    return;
  }
  const int slot = sessions.FreeSlot(si);
  if (slot < 0 || state_.free_connections.empty()) {
    members_.CloseIfEmpty(si);
    state_.Drop(DropReason::kServerFull, from);
    return outbox_.SendDenied(
        slot < 0 ? protocol::DenyReason::kSessionFull : protocol::DenyReason::kServerFull,
        ct.token.server_to_client_key, from);
  }
  const std::uint16_t ci = state_.free_connections.back();
  state_.free_connections.pop_back();
  Connection& c = state_.connections[ci];
  members_.InitConnection(c, si, slot, ct, nonce, from, now);
  sessions.Join(si, slot, ci, c.participant_id);
  counters.connections_accepted.Add();
  state_.UpdateGauges();
  SendWelcome(c, now);
  control_.Broadcast(si, {protocol::RosterKind::kJoin, c.slot, c.role, c.participant_id}, ci);
  control_.QueueSnapshot(c);
  FACECAST_LOG_INFO("participant %u joined session %s as %s (slot %d, %d members)",
                    c.participant_id, sessions.label(si).text,
                    std::string(protocol::ToString(c.role)).c_str(), slot, sessions.members(si));
}

void Handshake::SendWelcome(Connection& c, std::uint64_t now) {
  protocol::Welcome w;
  w.connection_id = state_.ConnectionId(c);
  w.slot = c.slot;
  w.max_participants = static_cast<std::uint8_t>(state_.config.max_participants);
  w.timeout_ms = static_cast<std::uint32_t>(c.timeout_us / 1000);
  w.heartbeat_ms = static_cast<std::uint32_t>(state_.config.heartbeat_ms);
  w.server_time_us = now;
  outbox_.SendWelcome(c, w, now);
}

}  // namespace facecast::server
