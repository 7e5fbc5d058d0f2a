// The server side of one member's reliable control channel (PROTOCOL.md, "Sessions, relay and the
// control channel"): a ring of roster messages not yet acked, in a caller-owned span sized once.
// Entry k of the ring has control id first_id() + k (mod 2^16); ids start at 0 with every
// connection (Reset()). Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (the server thread).
#pragma once

#include <cstdint>
#include <span>

#include "facecast/protocol/wire.h"

namespace facecast::server {

class ControlQueue {
 public:
  ControlQueue() = default;
  explicit ControlQueue(std::span<protocol::RosterMessage> storage) : ring_(storage) {}

  // Empties the queue and restarts ids at 0 (a new connection, or a replacement).
  void Reset() {
    head_ = count_ = 0;
    first_id_ = 0;
  }
  // Queues `m` with the next id; false (nothing queued) when the ring is full.
  bool Push(const protocol::RosterMessage& m) {
    if (count_ == static_cast<int>(ring_.size())) return false;
    ring_[(static_cast<std::size_t>(head_) + count_) % ring_.size()] = m;
    ++count_;
    return true;
  }
  // The client's ack: it expects `next_expected` next, so every id before it arrived. An ack of
  // nothing new, or of more than is queued (stale or bogus), changes nothing. Returns how many
  // messages it removed.
  int Ack(std::uint16_t next_expected) {
    const int acked = static_cast<std::uint16_t>(next_expected - first_id_);
    if (acked == 0 || acked > count_) return 0;
    head_ = static_cast<int>((static_cast<std::size_t>(head_) + acked) % ring_.size());
    count_ -= acked;
    first_id_ = static_cast<std::uint16_t>(first_id_ + acked);
    return acked;
  }
  // Copies the oldest unacked messages (at most out.size()) into `out`; returns how many. They
  // have ids first_id(), first_id() + 1, ...
  int Oldest(std::span<protocol::RosterMessage> out) const {
    const int n = count_ < static_cast<int>(out.size()) ? count_ : static_cast<int>(out.size());
    for (int i = 0; i < n; ++i)
      out[static_cast<std::size_t>(i)] =
          ring_[(static_cast<std::size_t>(head_) + i) % ring_.size()];
    return n;
  }
  std::uint16_t first_id() const { return first_id_; }
  int count() const { return count_; }
  int capacity() const { return static_cast<int>(ring_.size()); }

 private:
  std::span<protocol::RosterMessage> ring_;
  int head_ = 0, count_ = 0;
  std::uint16_t first_id_ = 0;
};

}  // namespace facecast::server
