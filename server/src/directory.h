// The server's side of the session directory (server/README.md, "Session directory"): a thread of
// its own that registers this server in Redis, renews its heartbeat and its sessions' assignments
// every second, and removes it on a graceful stop. The relay thread only hands it a snapshot of
// its sessions (allocation-free, under a mutex held for a copy) and reads a few atomics; a slow or
// absent Redis never blocks relaying.
//
// Thread-safety: Update(), drain_published() and the getters from any thread (the relay's);
// Start()/Stop() from the owner.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "facecast/protocol/token.h"
#include "facecast/shared/status.h"

namespace facecast::directory {
class RedisConnection;
struct RedisReply;
}  // namespace facecast::directory

namespace facecast::server {

struct DirectoryOptions {
  std::string url;             // redis://HOST:PORT[/DB]
  std::string public_address;  // HOST:PORT written into tokens for this server.
  int capacity = 0;            // Participants this server accepts.
  int heartbeat_ttl_ms = 3000;
  int heartbeat_interval_ms = 1000;
  int assignment_ttl_ms = 60000;  // A session's assignment outlives its last renewal this long.
};

// The sessions as the relay last saw them, in storage sized once.
class DirectorySnapshot {
 public:
  struct Member {
    std::uint32_t participant_id = 0;
    protocol::Role role = protocol::Role::kPublish;
  };
  struct Session {
    std::uint64_t id = 0;
    int first = 0, count = 0;  // Range in members().
  };
  void Reserve(int sessions, int members);
  void Clear();
  void AddSession(std::uint64_t id);  // The members that follow belong to it.
  void AddMember(std::uint32_t participant_id, protocol::Role role);
  const std::vector<Session>& sessions() const { return sessions_; }
  const std::vector<Member>& members() const { return members_; }
  int load = 0;
  bool draining = false;

 private:
  std::vector<Session> sessions_;
  std::vector<Member> members_;
};

class Directory {
 public:
  // `parts`: one snapshot part per relay thread, each sized for `max_sessions` of its own.
  Directory(DirectoryOptions options, int max_sessions, int max_participants, int parts = 1);
  ~Directory();  // Stop().
  Directory(const Directory&) = delete;
  Directory& operator=(const Directory&) = delete;

  static Status Validate(const DirectoryOptions& options);
  void Start();
  // Deregisters (one attempt) and joins the thread. Idempotent.
  void Stop();

  // Relay thread `part`: `fill(DirectorySnapshot&)` rewrites its part of the snapshot under the
  // lock (the published snapshot is the parts together: their sessions, the sum of their loads,
  // draining when any part is). With `draining`, the thread publishes at once, and
  // drain_published() turns true after that publish (or after a failed attempt: an absent Redis
  // must not hold up a drain).
  template <typename Fill>
  void Update(int part, Fill&& fill) {
    std::lock_guard lock(mutex_);
    DirectorySnapshot& snapshot = parts_[static_cast<std::size_t>(part)];
    const bool was_draining = snapshot.draining;
    fill(snapshot);
    if (snapshot.draining && !was_draining) {
      wake_ = true;
      wake_cv_.notify_one();
    }
  }
  template <typename Fill>
  void Update(Fill&& fill) {
    Update(0, std::forward<Fill>(fill));
  }
  bool drain_published() const { return drain_published_.load(); }
  // Relay thread: calls `each(session_id)` for every session of ours that the last heartbeat
  // found assigned to another server (a split after a partition from Redis), once each.
  template <typename Each>
  void TakeElsewhere(Each&& each) {
    std::lock_guard lock(mutex_);
    for (std::uint64_t id : elsewhere_) each(id);
    elsewhere_.clear();
  }
  bool up() const { return up_.load(); }
  std::uint64_t updates() const { return updates_.load(); }
  std::uint64_t errors() const { return errors_.load(); }
  std::uint64_t commands() const { return commands_.load(); }
  const DirectoryOptions& options() const { return options_; }

 private:
  // The directory thread's steps (Loop: per tick, until Stop).
  void Loop();
  // Waits until `until`, a drain or Stop; false on Stop, else the parts are copied into copy_.
  bool WaitAndCopyParts(std::chrono::steady_clock::time_point until);
  std::vector<std::string> HeartbeatArgs() const;  // Of copy_.
  void Heartbeat(directory::RedisConnection& redis);
  void HeartbeatTaken(const directory::RedisConnection& redis, const directory::RedisReply& reply);
  void HeartbeatFailed(const Status& why);
  void Deregister(directory::RedisConnection& redis);  // One attempt.

  DirectoryOptions options_;
  std::mutex mutex_;
  std::condition_variable wake_cv_;
  bool wake_ = false, stop_ = false;
  std::vector<DirectorySnapshot> parts_;  // One per relay thread.
  DirectorySnapshot copy_;                // The directory thread's, filled under the lock.
  std::vector<std::uint64_t> elsewhere_;  // Reserved to every part's sessions: no growth.
  // The directory thread's own: whether the current outage was logged, and its failures so far.
  bool logged_down_ = false;
  std::uint64_t failures_since_log_ = 0;
  std::atomic<bool> up_{false}, drain_published_{false};
  std::atomic<std::uint64_t> updates_{0}, errors_{0}, commands_{0};
  std::thread thread_;
};

}  // namespace facecast::server
