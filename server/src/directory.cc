#include "directory.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "facecast/directory/redis.h"
#include "facecast/directory/schema.h"
#include "facecast/shared/endpoint.h"
#include "facecast/shared/log.h"

namespace facecast::server {

void DirectorySnapshot::Reserve(int sessions, int members) {
  sessions_.reserve(static_cast<std::size_t>(sessions));
  members_.reserve(static_cast<std::size_t>(members));
}
void DirectorySnapshot::Clear() {
  sessions_.clear();
  members_.clear();
}
void DirectorySnapshot::AddSession(std::uint64_t id) {
  if (sessions_.size() == sessions_.capacity()) return;  // Never grow on the relay thread.
  sessions_.push_back({id, static_cast<int>(members_.size()), 0});
}
void DirectorySnapshot::AddMember(std::uint32_t participant_id, protocol::Role role) {
  if (sessions_.empty() || members_.size() == members_.capacity()) return;
  members_.push_back({participant_id, role});
  ++sessions_.back().count;
}

Directory::Directory(DirectoryOptions options, int max_sessions, int max_participants, int parts)
    : options_(std::move(options)), parts_(static_cast<std::size_t>(std::max(parts, 1))) {
  for (DirectorySnapshot& part : parts_)
    part.Reserve(max_sessions, max_sessions * max_participants);
  const int n = static_cast<int>(parts_.size());
  copy_.Reserve(n * max_sessions, n * max_sessions * max_participants);
  elsewhere_.reserve(static_cast<std::size_t>(n) * static_cast<std::size_t>(max_sessions));
}

Directory::~Directory() { Stop(); }

Status Directory::Validate(const DirectoryOptions& o) {
  if (Result<directory::RedisUrl> url = directory::ParseRedisUrl(o.url); !url.ok())
    return Status::Error("directory: " + url.message());
  if (Result<Endpoint> a = ParseHostPort(o.public_address); !a.ok())
    return Status::Error("public-address: " + a.message());
  if (o.capacity < 1) return Status::Error("capacity: expected at least 1");
  if (o.heartbeat_ttl_ms < 2 * o.heartbeat_interval_ms)
    return Status::Error("directory-ttl-ms: expected at least twice the heartbeat interval");
  return Status::Ok();
}

void Directory::Start() {
  thread_ = std::thread([this] { Loop(); });
}

void Directory::Stop() {
  {
    std::lock_guard lock(mutex_);
    if (stop_ && !thread_.joinable()) return;
    stop_ = true;
    wake_ = true;
  }
  wake_cv_.notify_one();
  if (thread_.joinable()) thread_.join();
}

// Per tick: wait for the interval (or a drain, or Stop), copy the relay threads' parts, send the
// heartbeat and note what it said. On Stop: deregister.
void Directory::Loop() {
  directory::RedisConnection redis(*directory::ParseRedisUrl(options_.url), 500);
  auto next = std::chrono::steady_clock::now();
  while (WaitAndCopyParts(next)) {
    next = std::chrono::steady_clock::now() +
           std::chrono::milliseconds(options_.heartbeat_interval_ms);
    Heartbeat(redis);
    if (copy_.draining) drain_published_.store(true);
  }
  Deregister(redis);
}

bool Directory::WaitAndCopyParts(std::chrono::steady_clock::time_point until) {
  std::unique_lock lock(mutex_);
  wake_cv_.wait_until(lock, until, [this] { return wake_; });
  wake_ = false;
  if (stop_) return false;
  // The parts (one per relay thread, each owning whole sessions) into one snapshot.
  copy_.Clear();
  copy_.load = 0;
  copy_.draining = false;
  for (const DirectorySnapshot& part : parts_) {
    for (const DirectorySnapshot::Session& s : part.sessions()) {
      copy_.AddSession(s.id);
      for (int i = 0; i < s.count; ++i) {
        const DirectorySnapshot::Member& m = part.members()[s.first + i];
        copy_.AddMember(m.participant_id, m.role);
      }
    }
    copy_.load += part.load;
    copy_.draining = copy_.draining || part.draining;
  }
  return true;
}

// The heartbeat script's arguments (directory/schema.h): this server, its TTL, the time, its
// capacity, load and session count, whether it drains, then each session's id and members.
std::vector<std::string> Directory::HeartbeatArgs() const {
  const auto now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
  std::vector<std::string> args = {
      options_.public_address,    std::to_string(options_.heartbeat_ttl_ms),
      std::to_string(now_ms),     std::to_string(options_.capacity),
      std::to_string(copy_.load), std::to_string(copy_.sessions().size()),
      copy_.draining ? "1" : "0", std::to_string(options_.assignment_ttl_ms)};
  for (const DirectorySnapshot::Session& s : copy_.sessions()) {
    args.push_back(directory::SessionKeyId(s.id));
    std::string members;
    for (int i = 0; i < s.count; ++i) {
      const DirectorySnapshot::Member& m = copy_.members()[s.first + i];
      if (!members.empty()) members += ',';
      members += std::to_string(m.participant_id) + ":" + std::string(protocol::ToString(m.role));
    }
    args.push_back(members);
  }
  return args;
}

void Directory::Heartbeat(directory::RedisConnection& redis) {
  Result<directory::RedisReply> r = redis.Script(directory::kHeartbeatScript, {}, HeartbeatArgs());
  commands_.store(redis.commands_sent());
  if (r.ok()) {
    HeartbeatTaken(redis, *r);
  } else {
    HeartbeatFailed(r.status());
  }
}

// Logs the first registration, or the way back after failures; takes the sessions the reply
// says are assigned elsewhere.
void Directory::HeartbeatTaken(const directory::RedisConnection& redis,
                               const directory::RedisReply& reply) {
  updates_.fetch_add(1);
  if (!up_.exchange(true)) {
    if (logged_down_) {
      FACECAST_LOG_WARNING("directory: %s reachable again after %llu failed heartbeats",
                           redis.url().ToString().c_str(),
                           static_cast<unsigned long long>(failures_since_log_));
    } else {
      FACECAST_LOG_INFO("directory: registered %s (capacity %d, heartbeat TTL %d ms) in %s",
                        options_.public_address.c_str(), options_.capacity,
                        options_.heartbeat_ttl_ms, redis.url().ToString().c_str());
    }
    logged_down_ = false;
    failures_since_log_ = 0;
  }
  if (reply.kind != directory::RedisReply::kArray || reply.elements.empty()) return;
  FACECAST_LOG_WARNING(
      "directory: %zu of this server's sessions are assigned elsewhere: moving their members",
      reply.elements.size());
  std::lock_guard lock(mutex_);
  for (const directory::RedisReply& id : reply.elements) {
    if (elsewhere_.size() < elsewhere_.capacity())
      elsewhere_.push_back(std::strtoull(id.text.c_str(), nullptr, 16));
  }
}

// Counted every time, logged once per outage (relaying goes on; only new assignments and
// failover depend on the directory).
void Directory::HeartbeatFailed(const Status& why) {
  errors_.fetch_add(1);
  ++failures_since_log_;
  if (up_.exchange(false) || !logged_down_) {
    FACECAST_LOG_WARNING("directory: heartbeat failed (%s); relaying continues, retrying",
                         why.message().c_str());
    logged_down_ = true;
  }
}

void Directory::Deregister(directory::RedisConnection& redis) {
  Result<directory::RedisReply> r =
      redis.Script(directory::kDeregisterScript, {}, {options_.public_address});
  commands_.store(redis.commands_sent());
  if (r.ok()) {
    FACECAST_LOG_INFO("directory: deregistered %s", options_.public_address.c_str());
  } else {
    FACECAST_LOG_WARNING("directory: could not deregister (%s); its heartbeat expires by itself",
                         r.message().c_str());
  }
}

}  // namespace facecast::server
