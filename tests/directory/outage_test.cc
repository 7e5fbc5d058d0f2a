// A Redis outage (the real redis-server killed, later started again on its port) does not stop
// relaying of running sessions; the server says so in its log and metrics, and registers again
// when Redis is back. And a split (a session of ours assigned elsewhere) moves its members.
#include <gtest/gtest.h>

#include "cluster.h"

namespace facecast::testing {
namespace {

TEST(DirectoryOutage, RelayingGoesOnAndTheServerRegistersAgain) {
  Cluster cluster("facecast_outage", 1);
  if (!cluster.Ready()) return;
  Mesh mesh(cluster, 1, 2);
  ASSERT_EQ(mesh.members().size(), 2u);
  mesh.Mark(0);
  ASSERT_TRUE(WaitUntil([&] { return mesh.AllBack(); }, 15000));
  EXPECT_EQ(cluster.Metric(0, "facecast_directory_up"), 1);

  cluster.redis().Kill();
  ASSERT_TRUE(WaitUntil([&] { return cluster.Metric(0, "facecast_directory_up") == 0; }, 5000))
      << "the server's metrics never showed the outage";
  EXPECT_GT(cluster.Metric(0, "facecast_directory_errors_total"), 0);
  // Frames still flow both ways, well past the heartbeat TTL.
  const std::uint64_t received = mesh.Received();
  std::this_thread::sleep_for(std::chrono::milliseconds(cluster.ttl_ms() + 500));
  mesh.Mark(NowUs());
  EXPECT_TRUE(WaitUntil([&] { return mesh.AllBack(); }, 1000));
  EXPECT_GT(mesh.Received(), received + 360u);  // ~3.5 s x 60 Hz x 2, minus slack (2 x 60 x 3).
  for (const auto& m : mesh.members()) EXPECT_EQ(m->client->state(), client::State::kConnected);
  const std::string log = ReadText(cluster.server(0).log());
  EXPECT_NE(log.find("heartbeat failed"), std::string::npos) << log;
  EXPECT_NE(log.find("relaying continues"), std::string::npos) << log;

  cluster.redis().Start();  // Empty: it kept nothing (no persistence), as after a real loss.
  ASSERT_TRUE(cluster.redis().ready());
  directory::RedisConnection redis = cluster.redis().Connect();
  EXPECT_TRUE(WaitUntil(
      [&] {
        auto r = redis.Command({"EXISTS", "facecast:alive:" + cluster.address(0)});
        return r.ok() && r->integer == 1;
      },
      5000));
  // Its running session is claimed back for it, so new participants land with the others.
  EXPECT_TRUE(WaitUntil([&] { return cluster.ServerOf("room0") == cluster.address(0); }, 3000));
  EXPECT_TRUE(WaitUntil([&] { return cluster.Metric(0, "facecast_directory_up") == 1; }, 3000));
  EXPECT_NE(ReadText(cluster.server(0).log()).find("reachable again"), std::string::npos);

  // A split (as after a partition: the directory gave the session to another server, here a dead
  // one): the server tells the members to move; they ask the token service, which puts the
  // session back on a live server, and they hear each other again.
  std::uint64_t connects = 0;
  for (const auto& m : mesh.members()) connects += m->client->stats().connects;
  ASSERT_TRUE(redis
                  .Command({"SET",
                            "facecast:session:" +
                                directory::SessionKeyId(protocol::SessionIdFromName("room0")),
                            "127.0.0.1:1", "PX", "60000"})
                  .ok());
  EXPECT_TRUE(WaitUntil(
      [&] {
        std::uint64_t n = 0;
        for (const auto& m : mesh.members()) n += m->client->stats().connects;
        return n >= connects + 2;
      },
      5000));
  mesh.Mark(NowUs());
  EXPECT_TRUE(WaitUntil([&] { return mesh.AllBack(); }, 3000));
  EXPECT_EQ(cluster.ServerOf("room0"), cluster.address(0));
  // The log names the session as the token sealed it (layout 2), with the id the directory uses.
  EXPECT_NE(ReadText(cluster.server(0).log())
                .find("session 'room0' (" +
                      directory::SessionKeyId(protocol::SessionIdFromName("room0")) +
                      ") is assigned to another server: told its 2"),
            std::string::npos)
      << ReadText(cluster.server(0).log());
}

}  // namespace
}  // namespace facecast::testing
