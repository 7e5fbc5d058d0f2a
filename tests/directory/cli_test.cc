// The tools with --token-url as a user runs them: `facecast-capture publish` gets its token from
// the token service, logs "connected to HOST:PORT at UNIX_SECONDS.FRACTION", and follows its
// session to another server when its own is drained; wrong flag combinations are refused.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "cluster.h"

namespace facecast::testing {
namespace {

using test_support::Shell;

TEST(TokenUrlCli, WrongFlagCombinationsAreRefused) {
  std::string out;
  // publish reads its CSV before it connects: give it a real one.
  const fs::path csv = fs::temp_directory_path() / ("facecast_tu_" + std::to_string(::getpid()));
  std::ofstream(csv) << "t,x.jawOpen\n0,0\n1,1\n";
  const std::string base = Bin("facecast-capture") + " publish --play " + csv.string();
  EXPECT_EQ(Shell(base, &out), 2) << out;
  EXPECT_NE(out.find("give either --token FILE or --token-url URL --participant N"),
            std::string::npos)
      << out;
  EXPECT_EQ(Shell(base + " --token-url http://127.0.0.1:1/v1/sessions/a/tokens", &out), 2) << out;
  EXPECT_NE(out.find("--participant: expected 1..4294967295"), std::string::npos) << out;
  EXPECT_EQ(Shell(base + " --token-url ftp://x --participant 1", &out), 2) << out;
  EXPECT_NE(out.find("expected http://HOST:PORT/v1/sessions/NAME/tokens"), std::string::npos)
      << out;
  // Nobody serves there: asked again for --token-wait, then an error that says what to check.
  const int port = FreePort(SOCK_STREAM);
  EXPECT_EQ(Shell(base + " --token-url http://127.0.0.1:" + std::to_string(port) +
                      "/v1/sessions/a/tokens --participant 1 --token-wait 0.5",
                  &out),
            1)
      << out;
  EXPECT_NE(out.find("cannot connect"), std::string::npos) << out;
  EXPECT_NE(out.find("is facecast-token serve running there?"), std::string::npos) << out;
  EXPECT_EQ(Shell(base + " --token-url http://127.0.0.1:1/v1/sessions/a/tokens --participant 1 "
                         "--token-wait -1",
                  &out),
            2)
      << out;
  EXPECT_NE(out.find("--token-wait: expected 0..86400 seconds"), std::string::npos) << out;
  // A token file is not waited for: --token-wait with --token is a mistake, said as such.
  EXPECT_EQ(Shell(base + " --token some.token --token-wait 5", &out), 2) << out;
  EXPECT_NE(out.find("--participant, --token-auth and --token-wait go with --token-url"),
            std::string::npos)
      << out;
  EXPECT_EQ(Shell(Bin("facecast-bridge") + " vrchat-out --token some.token --token-wait 5", &out),
            2)
      << out;
  EXPECT_NE(out.find("--token-participant, --token-auth and --token-wait go with --token-url"),
            std::string::npos)
      << out;
  EXPECT_EQ(
      Shell(Bin("facecast-viewer") + " --token-url http://127.0.0.1:1/v1/sessions/a/tokens", &out),
      2)
      << out;
  EXPECT_NE(out.find("--token-url goes with --participant"), std::string::npos) << out;
  EXPECT_EQ(Shell(Bin("facecast-viewer") + " --token-wait 5", &out), 2) << out;
  EXPECT_NE(out.find("--participant and --token-wait go with --token-url"), std::string::npos)
      << out;
  fs::remove(csv);
}

TEST(TokenUrlCli, PublishFollowsItsSessionWhenTheServerDrains) {
  Cluster cluster("facecast_tokenurl_cli", 2);
  if (!cluster.Ready()) return;
  const fs::path csv = cluster.dir() / "curves.csv";
  {
    std::ofstream f(csv);
    f << "t,x.jawOpen\n";
    for (int i = 0; i <= 100; ++i) f << i * 0.1 << "," << (i % 10) / 10.0 << "\n";
  }
  // A watcher (in process) and the publisher (the real tool) in one session.
  client::TokenSource source;
  source.url = cluster.TokenUrl("cli-room");
  source.participant_id = 50;
  source.role = protocol::Role::kSubscribe;
  auto watcher = client::Client::Create({}, source);
  ASSERT_TRUE(watcher.ok()) << watcher.message();
  const std::string first = cluster.ServerOf("cli-room");
  ASSERT_GE(cluster.IndexOf(first), 0);
  const fs::path log = cluster.dir() / "publish.log";
  const double started =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  Child publish({Bin("facecast-capture"), "publish", "--token-url", source.url, "--participant",
                 "1", "--play", csv.string(), "--seconds", "8"},
                log);
  client::MemberStats ms;
  ASSERT_TRUE(
      WaitUntil([&] { return (*watcher)->Stats(1, &ms) && ms.frames_received > 10; }, 10000))
      << ReadText(log);

  const double drained_unix =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  cluster.server(cluster.IndexOf(first)).Signal(SIGTERM);  // Drain: everyone must move.
  // The drained server relays on while its members move, so a frame after the signal proves
  // nothing: wait for the watcher to be on the other server, then for the publisher's frames there
  // (only a publisher that moved too can reach it there).
  std::uint64_t moved_us = 0;
  ASSERT_TRUE(WaitUntil(
      [&] {
        if (moved_us == 0 && (*watcher)->server_address() != first) moved_us = NowUs();
        return moved_us != 0 && (*watcher)->Stats(1, &ms) && ms.last_arrival_us > moved_us &&
               ms.frames_received > 5;
      },
      5000))
      << "watcher on " << (*watcher)->server_address() << "\n"
      << ReadText(log);
  EXPECT_NE(cluster.ServerOf("cli-room"), first);
  const int status = publish.Wait(15000);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadText(log);
  const std::string text = ReadText(log);
  // Two connections logged, first to the drained server, then to the other one, with times.
  const std::size_t one = text.find("connected to " + first + " at ");
  ASSERT_NE(one, std::string::npos) << text;
  const std::string second = cluster.address(1 - cluster.IndexOf(first));
  const std::size_t two = text.find("connected to " + second + " at ", one);
  ASSERT_NE(two, std::string::npos) << text;
  const double at1 = std::strtod(text.c_str() + one + 13 + first.size() + 4, nullptr);
  const double at2 = std::strtod(text.c_str() + two + 13 + second.size() + 4, nullptr);
  EXPECT_GT(at1, started - 1);
  EXPECT_LT(at1, drained_unix);
  // The move follows the drain within the 5 s waited for above (the publisher's start-up, which
  // load can stretch, is not part of it).
  EXPECT_GT(at2, drained_unix);
  EXPECT_LT(at2 - drained_unix, 5);
}

// The bridges take --token-url too: vmc-in publishes (its own id is --participant), the -out
// bridges subscribe (--participant is whom they follow, so their own id is --token-participant).
TEST(TokenUrlCli, BridgesJoinThroughTheTokenService) {
  Cluster cluster("facecast_tokenurl_bridge", 1);
  if (!cluster.Ready()) return;
  const std::string url = cluster.TokenUrl("bridge-room");
  std::string out;
  EXPECT_EQ(Shell(Bin("facecast-bridge") + " vrchat-out --token-url " + url, &out), 2) << out;
  EXPECT_NE(out.find("--token-participant: expected 1..4294967295"), std::string::npos) << out;

  client::TokenSource source;
  source.url = url;
  source.participant_id = 50;
  source.role = protocol::Role::kSubscribe;
  auto watcher = client::Client::Create({}, source);
  ASSERT_TRUE(watcher.ok()) << watcher.message();
  const int vmc_port = FreePort(SOCK_DGRAM), osc_port = FreePort(SOCK_DGRAM);
  const fs::path in_log = cluster.dir() / "vmc-in.log", out_log = cluster.dir() / "vmc-out.log";
  Child in({Bin("facecast-bridge"), "vmc-in", "--listen", "127.0.0.1:" + std::to_string(vmc_port),
            "--token-url", url, "--participant", "8", "--seconds", "6"},
           in_log);
  Child follow(
      {Bin("facecast-bridge"), "vmc-out", "--to", "127.0.0.1:" + std::to_string(osc_port),
       "--token-url", url, "--token-participant", "9", "--participant", "8", "--seconds", "4"},
      out_log);
  auto in_roster = [&](std::uint32_t id) {
    for (const client::Member& m : (*watcher)->Roster())
      if (m.participant_id == id) return true;
    return false;
  };
  EXPECT_TRUE(WaitUntil([&] { return in_roster(8) && in_roster(9); }, 10000))
      << ReadText(in_log) << ReadText(out_log);
  for (const client::Member& m : (*watcher)->Roster()) {
    if (m.participant_id == 8) {
      EXPECT_EQ(m.role, protocol::Role::kPublish);
    }
    if (m.participant_id == 9) {
      EXPECT_EQ(m.role, protocol::Role::kSubscribe);
    }
  }
  const int status = follow.Wait(15000);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadText(out_log);
  EXPECT_NE(ReadText(out_log).find("connected to " + cluster.address(0) + " at "),
            std::string::npos)
      << ReadText(out_log);
  in.Wait(15000);
}

}  // namespace
}  // namespace facecast::testing
