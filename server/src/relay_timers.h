// What one relay thread does on its 10 ms tick: each member that has been silent past its timeout
// (or whose control queue overflowed) is told and removed; unacked control messages are resent
// every control-resend-ms; a member the server has not sent to for heartbeat-ms gets a keepalive.
// Then the thread-wide feeds: once a second its part of the session directory's snapshot; on
// relay 0 the Agones health stamp (every tick) and load (once a second), the directory's health
// counters, and the stats line; while draining, the members told to move once the directory knows,
// and relay 0 stopping the server when everyone has gone. Part of facecast::server (not a public
// header).
//
// Thread-safety: none; one owner (its relay thread). TimerLinks reaches the other threads.
#pragma once

#include <cstdint>

#include "control_sender.h"
#include "directory.h"
#include "facecast/server/server.h"
#include "members.h"
#include "outbox.h"
#include "relay_state.h"
#include "session_directory.h"

namespace facecast::server {

// What a relay thread's timers reach beyond their thread: server.cc wires it to the other relay
// threads, the directory and the Agones SDK; unit tests to a recorder.
class TimerLinks {
 public:
  // Every relay thread's counters summed into `out` (allocates nothing).
  virtual void Total(Counters* out) const = 0;
  virtual Directory* directory() = 0;  // nullptr without --directory.
  virtual bool has_agones() const = 0;
  // The Agones health stamp (the relay loop is alive) and the load labels.
  virtual void AgonesAlive(std::uint64_t now) = 0;
  virtual void AgonesLoad(int sessions, int participants) = 0;
  virtual bool draining() const = 0;
  virtual std::uint64_t drain_deadline_us() const = 0;
  virtual void StopAll() = 0;
  // Runs RelayTimers::MoveElsewhere(session) on relay thread `owner`.
  virtual void MoveElsewhereOn(int owner, std::uint64_t session) = 0;

 protected:
  ~TimerLinks() = default;
};

class RelayTimers {
 public:
  // How often relay 0 sums every thread's counters for the Agones load.
  static constexpr std::uint64_t kLoadFeedIntervalUs = 1'000'000;
  static constexpr std::uint64_t kDirectoryIntervalUs = 1'000'000;

  RelayTimers(RelayState& state, Members& members, ControlSender& control, Outbox& outbox,
              SessionDirectory& owners, TimerLinks& links)
      : state_(state),
        members_(members),
        control_(control),
        outbox_(outbox),
        owners_(owners),
        links_(links) {}
  RelayTimers(const RelayTimers&) = delete;
  RelayTimers& operator=(const RelayTimers&) = delete;

  // One tick at `now`; `stopping`: this thread is stopping (no drain work then).
  void Tick(std::uint64_t now, bool stopping);
  // Tells the members of session `id` to move: the directory has it on another server.
  void MoveElsewhere(std::uint64_t id, std::uint64_t now);

 private:
  void MemberTick(std::uint64_t now);
  void DirectoryTick(std::uint64_t now);
  void DrainTick(std::uint64_t now);
  static unsigned long long ull(std::uint64_t v) { return static_cast<unsigned long long>(v); }

  RelayState& state_;
  Members& members_;
  ControlSender& control_;
  Outbox& outbox_;
  SessionDirectory& owners_;
  TimerLinks& links_;
  Counters stats_total_;  // Scratch for the sums (relay 0 only).
  std::uint64_t last_stats_us_ = 0;
  bool load_fed_ = false;  // The Agones load was fed once (at last_load_us_).
  std::uint64_t last_load_us_ = 0;
  std::uint64_t last_directory_us_ = 0;
  bool drain_snapshot_sent_ = false;  // This thread's snapshot since draining began says so.
  bool drain_told_ = false;           // Disconnect(move) sent (after the directory knew we drain).
};

}  // namespace facecast::server
