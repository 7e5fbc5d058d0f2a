// The per-packet path of an admitted member (PROTOCOL.md, "Sessions, relay and the control
// channel"): an encrypted datagram is matched to its connection by id, checked against the replay
// window, opened, rate-limited, and then a Frame is relayed to every other member of its session
// (its slot in front), a Keepalive acks the control channel and is answered, a Disconnect removes
// the member. Every drop is counted by reason. Allocates nothing. Part of facecast::server (not a
// public header).
//
// Thread-safety: none; one owner (its relay thread).
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "control_sender.h"
#include "facecast/protocol/wire.h"
#include "members.h"
#include "outbox.h"
#include "relay_state.h"
#include "udp_batch.h"

namespace facecast::server {

class RelayPath {
 public:
  RelayPath(RelayState& state, Members& members, ControlSender& control, Outbox& outbox)
      : state_(state), members_(members), control_(control), outbox_(outbox) {}
  RelayPath(const RelayPath&) = delete;
  RelayPath& operator=(const RelayPath&) = delete;

  // An encrypted client-to-server datagram whose header `h` was read.
  void HandleEncrypted(std::span<const std::uint8_t> d, const protocol::Header& h,
                       const RawAddress& from, std::uint64_t now);
  // The frame copies sent since the last call (the relay latency histogram counts them per batch).
  std::uint64_t TakeRelayedCopies() {
    const std::uint64_t n = relayed_copies_;
    relayed_copies_ = 0;
    return n;
  }

 private:
  void Relay(Connection& from_conn, std::span<const std::uint8_t> payload, const RawAddress& from,
             std::uint64_t now);

  RelayState& state_;
  Members& members_;
  ControlSender& control_;
  Outbox& outbox_;
  protocol::PlaintextCodec codec_;  // Reused protobuf messages: no allocation once warm.
  std::uint64_t relayed_copies_ = 0;
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> plain_{};        // What a client sent.
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> relay_plain_{};  // Slot + frame payload.
};

}  // namespace facecast::server
