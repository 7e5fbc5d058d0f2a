// One relay thread's state, shared by its units (handshake, relay path, control sender, members,
// timers): its connections and sessions, sized once from the config, its counters, and the
// accounting of dropped datagrams. Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (its relay thread). The counters may be read by anyone.
#pragma once

#include <cstdint>
#include <vector>

#include "control_queue.h"
#include "facecast/protocol/drop_reason.h"
#include "facecast/protocol/rate_limiter.h"
#include "facecast/protocol/replay_window.h"
#include "facecast/protocol/wire.h"
#include "facecast/server/config.h"
#include "facecast/server/server.h"
#include "facecast/shared/log.h"
#include "session_table.h"
#include "udp_batch.h"

namespace facecast::server {

// One member's connection: who it is, where it is, its keys and its control channel.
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

class RelayState {
 public:
  // Relay thread `index` of `threads`, holding up to `sessions` sessions of
  // config.max_participants members each.
  RelayState(const Config& config, int index, int threads, int sessions);
  RelayState(const RelayState&) = delete;
  RelayState& operator=(const RelayState&) = delete;

  // The connection's id on the wire: its local index * threads + this thread's index, so the
  // steering filter finds the owning thread from the id alone.
  std::uint16_t ConnectionId(const Connection& c) const {
    return static_cast<std::uint16_t>(LocalIndex(c) * threads + index);
  }
  int LocalIndex(const Connection& c) const { return static_cast<int>(&c - connections.data()); }
  // The connection in use with wire id `id` when this thread holds it, else nullptr.
  Connection* Find(unsigned id) {
    const unsigned local = id / static_cast<unsigned>(threads);
    if (id % static_cast<unsigned>(threads) != static_cast<unsigned>(index) ||
        local >= connections.size() || !connections[local].used) {
      return nullptr;
    }
    return &connections[local];
  }
  // The sessions and participants gauges from the tables.
  void UpdateGauges();
  // Counts a dropped datagram by reason; at debug level also logs it (at most 5 lines per 10 s).
  void Drop(protocol::DropReason reason, const RawAddress& from);

  const Config& config;
  const int index;
  const int threads;
  Counters counters;
  std::vector<Connection> connections;
  std::vector<std::uint16_t> free_connections;  // Local indices; the next one taken is back().
  SessionTable sessions;

 private:
  std::vector<protocol::RosterMessage> queue_storage_;  // Every connection's control ring.
  RateLimitedLog drop_log_{5, std::chrono::seconds(10)};
};

}  // namespace facecast::server
