#include "facecast/client/connection_watch.h"

#include <gtest/gtest.h>

namespace facecast::client {
namespace {

Event Make(Event::Kind kind) {
  Event e;
  e.kind = kind;
  return e;
}

TEST(ConnectionWatch, NoAnswerOnlyAfterTheHandshakeTimeoutAndOnlyOnce) {
  ConnectionWatch watch("127.0.0.1:9", 3000, 0, /*start_us=*/1'000'000);
  std::string problem;
  watch.Tick(1'000'000 + 2'999'000);
  EXPECT_FALSE(watch.TakeNewProblem(&problem));
  EXPECT_TRUE(watch.problem().empty());
  watch.Tick(1'000'000 + 3'000'000);
  ASSERT_TRUE(watch.TakeNewProblem(&problem));
  EXPECT_NE(problem.find("no answer from 127.0.0.1:9 after 3.0 s"), std::string::npos) << problem;
  EXPECT_FALSE(watch.fatal());
  watch.Tick(1'000'000 + 9'000'000);
  EXPECT_FALSE(watch.TakeNewProblem(&problem));  // Said once.
  // A connect clears it; a later silence is a reconnect, not "no answer".
  watch.OnEvent(Make(Event::kConnected));
  EXPECT_TRUE(watch.connected());
  EXPECT_TRUE(watch.problem().empty());
  watch.OnEvent(Make(Event::kDisconnected));
  watch.Tick(1'000'000 + 20'000'000);
  EXPECT_FALSE(watch.TakeNewProblem(&problem));
  EXPECT_TRUE(watch.ever_connected());
}

TEST(ConnectionWatch, ReplacedAndExpiredAreFatalRefusedIsNot) {
  ConnectionWatch refused("h:1", 3000, 0, 0);
  Event denied = Make(Event::kDenied);
  denied.deny_reason = protocol::DenyReason::kSessionFull;
  refused.OnEvent(denied);
  EXPECT_NE(refused.problem().find("refused the connection: the session is full"),
            std::string::npos)
      << refused.problem();
  EXPECT_FALSE(refused.fatal());

  ConnectionWatch replaced("h:1", 3000, 0, 0);
  replaced.OnEvent(Make(Event::kConnected));
  Event bye = Make(Event::kDisconnected);
  bye.reason = protocol::DisconnectReason::kReplaced;
  replaced.OnEvent(bye);
  EXPECT_TRUE(replaced.fatal());
  EXPECT_FALSE(replaced.connected());
  EXPECT_NE(replaced.problem().find("replaced by another connection with the same token"),
            std::string::npos);
  // A server stopping is not a replacement.
  ConnectionWatch stopped("h:1", 3000, 0, 0);
  Event stopping = Make(Event::kDisconnected);
  stopping.reason = protocol::DisconnectReason::kServerStopping;
  stopped.OnEvent(stopping);
  EXPECT_FALSE(stopped.fatal());

  ConnectionWatch expired("h:1", 3000, /*expire_unix_s=*/86400, 0);
  expired.OnEvent(Make(Event::kNeedToken));
  EXPECT_TRUE(expired.fatal());
  EXPECT_NE(expired.problem().find("expired at 1970-01-02 00:00:00 UTC"), std::string::npos)
      << expired.problem();
  // A fatal problem stays even if a connect event were to follow.
  expired.OnEvent(Make(Event::kConnected));
  EXPECT_FALSE(expired.problem().empty());
}

}  // namespace
}  // namespace facecast::client

namespace facecast::client {
namespace {

TEST(ConnectionWatch, FromEngineOptionsNamesTheServerTheClientReallyUses) {
  EngineOptions options;
  options.token.server_address = "10.0.0.5:40000";
  options.token.expire_unix_s = 86400;
  options.handshake_timeout_ms = 500;
  std::string problem;
  ConnectionWatch from_token(options, 0);
  from_token.Tick(500'000);
  ASSERT_TRUE(from_token.TakeNewProblem(&problem));
  EXPECT_NE(problem.find("no answer from 10.0.0.5:40000 after 0.5 s"), std::string::npos)
      << problem;
  options.server_override = "127.0.0.1:9";  // --server wins over the token's address.
  ConnectionWatch overridden(options, 0);
  overridden.Tick(500'000);
  ASSERT_TRUE(overridden.TakeNewProblem(&problem));
  EXPECT_NE(problem.find("no answer from 127.0.0.1:9 after 0.5 s"), std::string::npos) << problem;
  overridden.OnEvent(Event{Event::kNeedToken});
  EXPECT_NE(overridden.problem().find("expired at 1970-01-02 00:00:00 UTC"), std::string::npos);
}

}  // namespace
}  // namespace facecast::client
