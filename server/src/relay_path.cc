#include "relay_path.h"

#include <cstring>

#include "facecast/shared/log.h"

namespace facecast::server {

using protocol::DropReason;
using protocol::PacketType;

void RelayPath::HandleEncrypted(std::span<const std::uint8_t> d, const protocol::Header& h,
                                const RawAddress& from, std::uint64_t now) {
  // The steering filter sent it here because connection_id % threads is this thread's index.
  Connection* found = state_.Find(h.connection_id);
  if (found == nullptr) return state_.Drop(DropReason::kUnknownConnection, from);
  Connection& c = *found;
  Counters& counters = state_.counters;
  if (!c.replay.Check(h.sequence)) return state_.Drop(DropReason::kReplayed, from);
  const int n = protocol::OpenEncrypted(d, h, c.keys.client_to_server, plain_);
  if (n < 0) return state_.Drop(DropReason::kDecryptFailed, from);
  c.replay.Accept(h.sequence);
  if (!c.limiter.Take(now)) return state_.Drop(DropReason::kRateLimited, from);
  c.last_recv_us = now;
  if (!(c.address == from) && h.sequence == c.replay.highest()) {
    // NAT rebinding or roaming: the newest authenticated packet says where the member is now.
    c.address = from;
    counters.address_changes.Add();
    FACECAST_LOG_INFO("participant %u changed address", c.participant_id);
  }
  switch (h.type) {
    case PacketType::kFrame:
      return Relay(c, std::span(plain_.data(), n), from, now);
    case PacketType::kKeepalive: {
      protocol::ClientKeepalive ping;
      if (DropReason why = codec_.ReadClientKeepalive(std::span(plain_.data(), n), &ping);
          why != DropReason::kNone) {
        return state_.Drop(why, from);
      }
      control_.Ack(c, ping.next_control_id);
      return outbox_.SendKeepalive(c, ping.client_time_us, now);
    }
    case PacketType::kDisconnect: {
      protocol::DisconnectReason reason;
      if (DropReason why = codec_.ReadDisconnect(std::span(plain_.data(), n), &reason);
          why != DropReason::kNone) {
        return state_.Drop(why, from);
      }
      counters.disconnects.Add();
      return members_.RemoveConnection(c, protocol::RosterKind::kLeave, now);
    }
    default:
      return state_.Drop(DropReason::kBadPrefix, from);
  }
}

void RelayPath::Relay(Connection& from_conn, std::span<const std::uint8_t> payload,
                      const RawAddress& from, std::uint64_t now) {
  if (from_conn.role != protocol::Role::kPublish) return state_.Drop(DropReason::kForbidden, from);
  if (payload.empty() || payload.size() > protocol::kMaxFramePayload)
    return state_.Drop(DropReason::kMalformed, from);
  state_.counters.frames_received.Add();
  relay_plain_[0] = from_conn.slot;
  std::memcpy(&relay_plain_[1], payload.data(), payload.size());
  const std::span<const std::uint8_t> out(relay_plain_.data(), payload.size() + 1);

  const int self = state_.LocalIndex(from_conn);
  for (int slot = 0; slot < state_.config.max_participants; ++slot) {
    const int ci = state_.sessions.connection(from_conn.session, slot);
    if (ci < 0 || ci == self) continue;
    outbox_.SendEncrypted(state_.connections[ci], PacketType::kFrame, out, now);
    state_.counters.frames_relayed.Add();
    ++relayed_copies_;
  }
}

}  // namespace facecast::server
