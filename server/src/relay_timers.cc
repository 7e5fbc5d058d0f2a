#include "relay_timers.h"

#include "facecast/shared/log.h"

namespace facecast::server {

void RelayTimers::MemberTick(std::uint64_t now) {
  const Config& config = state_.config;
  Counters& counters = state_.counters;
  for (Connection& c : state_.connections) {
    if (!c.used) continue;
    if (c.overflowed || now - c.last_recv_us > c.timeout_us) {
      outbox_.SendDisconnect(c, protocol::DisconnectReason::kTimedOut, now, 1);
      counters.timeouts.Add();
      members_.RemoveConnection(c, protocol::RosterKind::kTimeout, now);
      continue;
    }
    if (c.control.count() > 0 &&
        now - c.last_control_send_us >= std::uint64_t(config.control_resend_ms) * 1000) {
      control_.SendControl(c, now);
      counters.control_retransmits.Add();
    }
    if (now - c.last_send_us >= std::uint64_t(config.heartbeat_ms) * 1000)
      outbox_.SendKeepalive(c, 0, now);
  }
  control_.FlushDirty(now);
  outbox_.Flush();
}

void RelayTimers::Tick(std::uint64_t now, bool stopping) {
  const Config& config = state_.config;
  const int index = state_.index;
  MemberTick(now);
  if (links_.directory() != nullptr) DirectoryTick(now);
  if (index == 0 && links_.has_agones()) {
    links_.AgonesAlive(now);
    // The labels change at most once a second on the SDK's side: summing every thread's counters
    // each 10 ms tick would be wasted.
    if (!load_fed_ || now - last_load_us_ >= kLoadFeedIntervalUs) {
      load_fed_ = true;
      last_load_us_ = now;
      links_.Total(&stats_total_);
      links_.AgonesLoad(static_cast<int>(stats_total_.sessions.Get()),
                        static_cast<int>(stats_total_.participants.Get()));
    }
  }
  if (links_.draining() && !stopping) DrainTick(now);
  if (index == 0 && config.stats_interval_s > 0 &&
      now - last_stats_us_ >= std::uint64_t(config.stats_interval_s) * 1'000'000) {
    last_stats_us_ = now;
    links_.Total(&stats_total_);
    const Counters& t = stats_total_;
    FACECAST_LOG_INFO(
        "stats: sessions %llu participants %llu in %llu out %llu relayed %llu dropped %llu "
        "replaced %llu",
        ull(t.sessions.Get()), ull(t.participants.Get()), ull(t.packets_in.Get()),
        ull(t.packets_out.Get()), ull(t.frames_relayed.Get()), ull(t.Dropped()),
        ull(t.connections_replaced.Get()));
  }
}

// Once a second: this thread's part of the directory's snapshot (its sessions and load); relay 0
// also puts the directory's health into the counters. While draining: the move once the
// directory knows, and (relay 0) the stop once every member has gone or the deadline passed.
void RelayTimers::DirectoryTick(std::uint64_t now) {
  Directory& d = *links_.directory();
  const bool draining = links_.draining();
  const int index = state_.index;
  Counters& counters = state_.counters;
  if (index == 0) {
    counters.directory_up.Set(d.up() ? 1 : 0);
    counters.directory_heartbeats.Set(d.updates());
    counters.directory_errors.Set(d.errors());
  }
  if (now - last_directory_us_ >= kDirectoryIntervalUs || (draining && !drain_snapshot_sent_)) {
    last_directory_us_ = now;
    drain_snapshot_sent_ = draining;
    d.Update(index, [this, draining](DirectorySnapshot& s) {
      const SessionTable& sessions = state_.sessions;
      s.Clear();
      for (int si = 0; si < sessions.capacity(); ++si) {
        if (!sessions.open(si)) continue;
        s.AddSession(sessions.id(si));
        for (int slot = 0; slot < state_.config.max_participants; ++slot) {
          const int ci = sessions.connection(si, slot);
          if (ci >= 0)
            s.AddMember(state_.connections[ci].participant_id, state_.connections[ci].role);
        }
      }
      s.load = static_cast<int>(state_.counters.participants.Get());
      s.draining = draining;
    });
  }
  // Sessions of ours the directory gives to another server (a split after a partition from
  // Redis): their members go there too, told by the thread that owns each.
  if (index == 0) {
    d.TakeElsewhere([this, now, draining, index](std::uint64_t id) {
      const int owner = owners_.Owner(id);
      if (owner < 0 || draining) return;
      if (owner == index) return MoveElsewhere(id, now);
      links_.MoveElsewhereOn(owner, id);
    });
  }
}

void RelayTimers::MoveElsewhere(std::uint64_t id, std::uint64_t now) {
  const SessionTable& sessions = state_.sessions;
  const int si = sessions.Find(id);
  if (si < 0) return;
  for (int slot = 0; slot < state_.config.max_participants; ++slot) {
    const int ci = sessions.connection(si, slot);
    if (ci >= 0)
      outbox_.SendDisconnect(state_.connections[ci], protocol::DisconnectReason::kMove, now, 3);
  }
  outbox_.Flush();
  FACECAST_LOG_WARNING("session %s is assigned to another server: told its %d members to move",
                       sessions.label(si).text, sessions.members(si));
}

// Draining: once the directory knows (it no longer names us), members are told to move; relay 0
// stops the server when every thread's members have gone, or at the deadline.
void RelayTimers::DrainTick(std::uint64_t now) {
  Directory* directory = links_.directory();
  if (!drain_told_ && (directory == nullptr || directory->drain_published())) {
    drain_told_ = true;
    std::uint64_t moved = 0;
    for (Connection& c : state_.connections) {
      if (!c.used) continue;
      outbox_.SendDisconnect(c, protocol::DisconnectReason::kMove, now, 3);
      ++moved;
    }
    outbox_.Flush();
    FACECAST_LOG_INFO("draining: relay %d told %llu members to move", state_.index, ull(moved));
  }
  if (state_.index != 0) return;
  links_.Total(&stats_total_);
  const std::uint64_t left = stats_total_.participants.Get();
  if (left == 0 || now >= links_.drain_deadline_us()) {
    FACECAST_LOG_INFO("draining: %s", left == 0 ? "every member has gone" : "deadline reached");
    links_.StopAll();
  }
}

}  // namespace facecast::server
