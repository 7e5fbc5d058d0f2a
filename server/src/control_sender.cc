#include "control_sender.h"

namespace facecast::server {

ControlSender::ControlSender(RelayState& state, Outbox& outbox) : state_(state), outbox_(outbox) {
  dirty_.reserve(state_.connections.size());
}

void ControlSender::QueueControl(Connection& c, const protocol::RosterMessage& m) {
  if (!c.control.Push(m)) {
    c.overflowed = true;
    return;
  }
  if (!c.dirty) {
    c.dirty = true;
    dirty_.push_back(static_cast<std::uint16_t>(state_.LocalIndex(c)));
  }
}

void ControlSender::Broadcast(int session, const protocol::RosterMessage& m, int except) {
  for (int slot = 0; slot < state_.config.max_participants; ++slot) {
    const int ci = state_.sessions.connection(session, slot);
    if (ci >= 0 && ci != except) QueueControl(state_.connections[ci], m);
  }
}

void ControlSender::QueueSnapshot(Connection& c) {
  for (int slot = 0; slot < state_.config.max_participants; ++slot) {
    const int ci = state_.sessions.connection(c.session, slot);
    if (ci < 0) continue;
    const Connection& m = state_.connections[ci];
    QueueControl(c, {protocol::RosterKind::kJoin, m.slot, m.role, m.participant_id});
  }
}

void ControlSender::SendControl(Connection& c, std::uint64_t now) {
  if (c.control.count() == 0) return;
  protocol::RosterMessage messages[protocol::kMaxControlMessagesPerPacket];
  const int n = c.control.Oldest(messages);
  outbox_.SendControl(c, c.control.first_id(), std::span(messages, n), now);
  c.last_control_send_us = now;
  state_.counters.control_sent.Add();
}

void ControlSender::FlushDirty(std::uint64_t now) {
  for (std::uint16_t local : dirty_) {
    Connection& c = state_.connections[local];
    c.dirty = false;
    if (c.used) SendControl(c, now);
  }
  dirty_.clear();
}

}  // namespace facecast::server
