// One relay thread's work without its socket and its loop: each received datagram goes to the
// handshake or the relay path, the batch ends with the queued control messages and one flush of
// the sends, a hand-off from another thread is answered, and the timers tick. server.cc runs one
// per relay thread over its socket; unit tests drive one with a recording sink and their own clock.
// Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (its relay thread). The counters may be read by anyone.
#pragma once

#include <atomic>
#include <cstdint>
#include <span>

#include "control_sender.h"
#include "facecast/protocol/rate_limiter.h"
#include "handshake.h"
#include "members.h"
#include "outbox.h"
#include "relay_path.h"
#include "relay_state.h"
#include "relay_timers.h"
#include "session_directory.h"
#include "udp_batch.h"

namespace facecast::server {

// What a relay thread shares with the others.
struct RelayLinks {
  SessionDirectory& owners;  // Which thread owns which session.
  HandshakeKeys keys;
  const std::atomic<bool>& draining;  // SIGTERM with a directory or Agones.
  Handshake::ForwardFn forward;       // Hand-offs to the owning thread.
  TimerLinks& timers;
};

class RelayCore {
 public:
  // Relay thread `index` of `threads`, holding up to `sessions` sessions; sends go to `sink`.
  RelayCore(const Config& config, int index, int threads, int sessions, DatagramSink& sink,
            RelayLinks links);
  RelayCore(const RelayCore&) = delete;
  RelayCore& operator=(const RelayCore&) = delete;

  // One received datagram (`truncated`: larger than the receive buffer).
  void HandleDatagram(std::span<const std::uint8_t> d, bool truncated, const RawAddress& from,
                      std::uint64_t now);
  // After a batch of HandleDatagram(): the control messages it queued, then every send.
  void EndBatch(std::uint64_t now) {
    control.FlushDirty(now);
    outbox.Flush();
  }
  // A hand-off from another relay thread, answered and flushed.
  void Receive(const Handoff& h, std::uint64_t now) {
    handshake.Receive(h, now);
    EndBatch(now);
  }

  RelayState state;
  Outbox outbox;
  ControlSender control;
  Members members;
  Handshake handshake;
  RelayPath relay;
  RelayTimers timers;

 private:
  protocol::SourceRateLimiter source_limiter_;  // Every datagram, per source, before any crypto.
};

}  // namespace facecast::server
