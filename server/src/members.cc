#include "members.h"

#include <algorithm>

#include "facecast/shared/log.h"

namespace facecast::server {

void Members::InitConnection(Connection& c, int session, int slot,
                             const protocol::ChallengeToken& ct,
                             const protocol::ChallengeNonce& nonce, const RawAddress& from,
                             std::uint64_t now) {
  const Config& config = state_.config;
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

void Members::RemoveConnection(Connection& c, protocol::RosterKind kind, std::uint64_t now) {
  SessionTable& sessions = state_.sessions;
  sessions.Leave(c.session, c.slot);
  c.used = false;
  state_.free_connections.push_back(static_cast<std::uint16_t>(state_.LocalIndex(c)));
  const protocol::RosterMessage m{kind, c.slot, c.role, c.participant_id};
  control_.Broadcast(c.session, m, -1);
  CloseIfEmpty(c.session);
  state_.UpdateGauges();
  FACECAST_LOG_INFO("participant %u %s (session %016llx, %d left)", c.participant_id,
                    kind == protocol::RosterKind::kTimeout ? "timed out" : "left",
                    static_cast<unsigned long long>(sessions.id(c.session)),
                    sessions.members(c.session));
  (void)now;
}

void Members::CloseIfEmpty(int s) {
  state_.sessions.CloseIfEmpty(s);
  if (!state_.sessions.open(s)) owners_.Release(state_.sessions.id(s), state_.index);
}

}  // namespace facecast::server
