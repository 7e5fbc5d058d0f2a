// The sending side of the members' reliable control channels (PROTOCOL.md, "Sessions, relay and
// the control channel"): roster messages are queued on each member's ControlQueue, the members
// that got new ones are sent one Control packet (their oldest unacked messages) at the end of the
// batch, and acks free the queue. A member whose queue fills up is marked overflowed (it does not
// ack; the timers drop it). Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (its relay thread).
#pragma once

#include <cstdint>
#include <vector>

#include "facecast/protocol/wire.h"
#include "outbox.h"
#include "relay_state.h"

namespace facecast::server {

class ControlSender {
 public:
  ControlSender(RelayState& state, Outbox& outbox);
  ControlSender(const ControlSender&) = delete;
  ControlSender& operator=(const ControlSender&) = delete;

  // Queues `m` for `c`; it goes out at FlushDirty().
  void QueueControl(Connection& c, const protocol::RosterMessage& m);
  // Queues `m` for every member of `session` but the connection with local index `except` (-1:
  // none).
  void Broadcast(int session, const protocol::RosterMessage& m, int except);
  // Queues a Join for every member of c's session, c included: what a new member needs to know.
  void QueueSnapshot(Connection& c);
  // Sends c's oldest unacked messages now (nothing when there are none).
  void SendControl(Connection& c, std::uint64_t now);
  // Sends every member with newly queued messages its Control packet.
  void FlushDirty(std::uint64_t now);
  // The client expects `next_expected` next.
  void Ack(Connection& c, std::uint16_t next_expected) { c.control.Ack(next_expected); }

 private:
  RelayState& state_;
  Outbox& outbox_;
  std::vector<std::uint16_t> dirty_;  // Local indices; reserved for every connection.
};

}  // namespace facecast::server
