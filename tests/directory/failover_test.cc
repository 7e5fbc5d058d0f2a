// Failover and drain on loopback with real parts: a real redis-server, three
// facecast-server processes registered in it, `facecast-token serve`, and four sessions of three
// in-process clients that get their tokens from the service and publish at 60 Hz. One server is
// killed with SIGKILL mid-stream (or drained with SIGTERM); the test measures the gap from then
// until every participant of its sessions hears every other member again, and the frames lost.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "cluster.h"

namespace facecast::testing {
namespace {

struct Outcome {
  std::vector<double> gaps;  // Per participant of the moved sessions, seconds.
  std::uint64_t expected = 0, received = 0;
  int moved_sessions = 0;
};

constexpr int kSessions = 4, kParticipants = 3;

std::vector<std::string> SessionsOn(Cluster& cluster, const std::string& address) {
  std::vector<std::string> out;
  for (int s = 0; s < kSessions; ++s) {
    const std::string name = "room" + std::to_string(s);
    if (cluster.ServerOf(name) == address) out.push_back(name);
  }
  return out;
}

// Runs the mesh, then hits the server of room0 with `signal`; fills `out`.
void RunFailover(int signal, Outcome* out, bool print_redis_load) {
  Cluster cluster(signal == SIGKILL ? "facecast_failover" : "facecast_drain", 3);
  if (!cluster.Ready()) return;
  Mesh mesh(cluster, kSessions, kParticipants);
  ASSERT_EQ(mesh.members().size(), static_cast<std::size_t>(kSessions * kParticipants));
  mesh.Mark(0);
  ASSERT_TRUE(WaitUntil([&] { return mesh.AllBack(); }, 20000))
      << "the mesh did not come up: " << ReadText(cluster.server(0).log());

  // Steady state: the directory's own load on Redis (heartbeats only, no token requests).
  const std::uint64_t commands_before = cluster.RedisCommands();
  const std::uint64_t evalsha_before = cluster.RedisCalls("evalsha");
  const auto steady_start = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  const double steady_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - steady_start).count();
  const double per_server =
      static_cast<double>(cluster.RedisCommands() - commands_before) / steady_s / 3.0;
  const double calls_per_server =
      static_cast<double>(cluster.RedisCalls("evalsha") - evalsha_before) / steady_s / 3.0;
  if (print_redis_load) {
    std::printf(
        "redis load: %.2f commands/s per server executed (%.2f script calls/s per server)\n",
        per_server, calls_per_server);
  }
  EXPECT_LT(per_server, 40.0);  // One script a second: a handful of keys per session.

  const std::string victim = cluster.ServerOf("room0");
  const int index = cluster.IndexOf(victim);
  ASSERT_GE(index, 0) << "room0 is assigned to '" << victim << "', not one of ours";
  const std::vector<std::string> moved = SessionsOn(cluster, victim);
  out->moved_sessions = static_cast<int>(moved.size());

  // The mesh came up right after the servers' first heartbeats, so without this the kill would
  // always land just after a heartbeat (the worst case, a full TTL until it expires): a random
  // phase samples the whole heartbeat period.
  std::this_thread::sleep_for(std::chrono::milliseconds(std::random_device()() % 1000));
  const std::uint64_t expected_before = mesh.ExpectedDeliveries();
  const std::uint64_t received_before = mesh.Received();
  const std::uint64_t kill_us = NowUs();
  mesh.Mark(kill_us, victim);
  cluster.server(index).Signal(signal);
  std::printf(
      "signal %d to %s at %.6f\n", signal, victim.c_str(),
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count());

  const int limit_ms = cluster.ttl_ms() + 1000;
  const bool back = WaitUntil([&] { return mesh.AllBack(); }, limit_ms + 6000);
  out->gaps = mesh.BackAfter(moved);
  std::string stuck;
  for (const auto& m : mesh.members()) {
    if (std::find(moved.begin(), moved.end(), m->session) == moved.end()) continue;
    stuck +=
        " " + m->session + "/" + std::to_string(m->id) + ":" + client::ToString(m->client->state());
  }
  ASSERT_TRUE(back) << "participants stuck after the " << (signal == SIGKILL ? "kill" : "drain")
                    << ":" << stuck << "\n"
                    << ReadText(cluster.dir() / "tokens.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  out->expected = mesh.ExpectedDeliveries() - expected_before;
  out->received = mesh.Received() - received_before;

  // Every moved session now lives on one live server, not the victim.
  for (const std::string& s : moved) {
    const std::string now = cluster.ServerOf(s);
    EXPECT_NE(now, victim) << s;
    EXPECT_GE(cluster.IndexOf(now), 0) << s;
  }
  if (signal == SIGTERM) {
    const int status = cluster.server(index).Wait(12000);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
    const std::string log = ReadText(cluster.server(index).log());
    EXPECT_NE(log.find("told"), std::string::npos) << log;
    EXPECT_NE(log.find("every member has gone"), std::string::npos) << log;
    EXPECT_NE(log.find("deregistered"), std::string::npos) << log;
  }
}

void Report(const char* what, const Outcome& o) {
  std::printf(
      "%s: %d sessions moved, gap p50 %.3f s, worst %.3f s over %zu participants; "
      "frames lost %lld of %llu expected deliveries\n",
      what, o.moved_sessions, Percentile(o.gaps, 0.5), Percentile(o.gaps, 1.0), o.gaps.size(),
      static_cast<long long>(o.expected) - static_cast<long long>(o.received),
      static_cast<unsigned long long>(o.expected));
}

TEST(Failover, KilledServersSessionsMoveWithinTheHeartbeatTtl) {
  Outcome o;
  RunFailover(SIGKILL, &o, true);
  if (HasFatalFailure() || o.gaps.empty()) return;
  Report("failover (kill -9)", o);
  // Goal: everyone back within TTL + 1 s (3 s heartbeat TTL).
  EXPECT_LE(Percentile(o.gaps, 1.0), 4.0);
  EXPECT_GE(o.moved_sessions, 1);
}

TEST(Failover, DrainedServerMovesItsMembersAndExits) {
  Outcome o;
  RunFailover(SIGTERM, &o, false);
  if (HasFatalFailure() || o.gaps.empty()) return;
  Report("drain (SIGTERM)", o);
  // A drain does not wait for a heartbeat to expire: members move as soon as they are told.
  EXPECT_LE(Percentile(o.gaps, 1.0), 2.0);
}

}  // namespace
}  // namespace facecast::testing
