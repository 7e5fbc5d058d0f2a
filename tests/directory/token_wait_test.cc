// Waiting for the first token as a user would (client/token_source.h, WaitForToken; the tools'
// --token-wait): a token service that is not ready yet (503), not listening yet, or slow is asked
// again with backoff until the wait runs out; a 4xx that will not fix itself fails at once; a 429's
// Retry-After is honoured. Real sockets throughout: a small HTTP service in the test (cpp-httplib)
// that answers as scripted, the real facecast-capture publish against it and a real
// facecast-server, and the real token service with no server registered yet, or started after
// `run` and a bridge (and never, for their error). And the viewer's session names the server it
// actually joined after a drain moved it.
#include <gtest/gtest.h>
#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "cluster.h"
#include "facecast/client/token_source.h"
#include "facecast/shared/log.h"
#include "facecast/viewer/session_subscription.h"

namespace facecast::testing {
namespace {

using Clock = std::chrono::steady_clock;
using test_support::Shell;

double SecondsSince(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// A token service stand-in on 127.0.0.1: each POST to /v1/sessions/NAME/tokens goes to `answer`
// with its number (1, 2, ...); Token() writes a real token (issued with `key` for `server`).
class ScriptedService {
 public:
  using Answer = std::function<void(int n, httplib::Response& res)>;
  ScriptedService(Answer answer, int port = 0) : answer_(std::move(answer)) {
    EXPECT_TRUE(protocol::InitCrypto());
    key_ = protocol::RandomKey();
    server_.Post(R"(/v1/sessions/([a-z0-9-]+)/tokens)", [this](const httplib::Request& req,
                                                               httplib::Response& res) {
      int n;
      {
        std::lock_guard lock(mutex_);
        times_.push_back(Clock::now());
        n = static_cast<int>(times_.size());
        session_ = req.matches[1];
        participant_ =
            static_cast<std::uint32_t>(std::stoul(req.body.substr(req.body.find(':') + 1)));
        role_ = req.body.find("subscribe") != std::string::npos ? protocol::Role::kSubscribe
                                                                : protocol::Role::kPublish;
      }
      answer_(n, res);
    });
    port_ = port > 0 ? (server_.bind_to_port("127.0.0.1", port) ? port : -1)
                     : server_.bind_to_any_port("127.0.0.1");
    EXPECT_GT(port_, 0);
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (port_ > 0 && !server_.is_running())
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~ScriptedService() {
    server_.stop();
    thread_.join();
  }

  std::string Url() const {
    return "http://127.0.0.1:" + std::to_string(port_) + "/v1/sessions/room/tokens";
  }
  // A real token for the request being answered, naming `server_address`.
  void Token(httplib::Response& res) {
    protocol::TokenRequest request;
    {
      std::lock_guard lock(mutex_);
      request.session_name = session_;
      request.participant_id = participant_;
      request.role = role_;
    }
    request.server_address = server_address;
    Result<protocol::ConnectToken> token =
        protocol::IssueToken(request, key_, protocol::UnixNowSeconds());
    ASSERT_TRUE(token.ok()) << token.message();
    const auto bytes = protocol::SerializeToken(*token);
    res.set_content(reinterpret_cast<const char*>(bytes.data()), bytes.size(),
                    "application/octet-stream");
  }
  static void Error(httplib::Response& res, int status, const std::string& why) {
    res.status = status;
    res.set_content("{\"error\":\"" + why + "\"}", "application/json");
  }
  std::vector<Clock::time_point> times() {
    std::lock_guard lock(mutex_);
    return times_;
  }
  const protocol::Key& key() const { return key_; }
  std::string server_address = "127.0.0.1:9";

 private:
  Answer answer_;
  protocol::Key key_;
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mutex_;
  std::vector<Clock::time_point> times_;
  std::string session_;
  std::uint32_t participant_ = 0;
  protocol::Role role_ = protocol::Role::kPublish;
};

constexpr char kNoServer[] =
    "no live facecast-server with free capacity is registered in the directory";

// The library's log lines while alive (the warnings WaitForToken writes).
class CapturedLog {
 public:
  CapturedLog() {
    SetLogSink([this](LogLevel, std::string_view line) {
      std::lock_guard lock(mutex_);
      lines_.emplace_back(line);
    });
  }
  ~CapturedLog() { SetLogSink({}); }
  std::vector<std::string> Containing(const std::string& text) {
    std::lock_guard lock(mutex_);
    std::vector<std::string> found;
    for (const std::string& l : lines_)
      if (l.find(text) != std::string::npos) found.push_back(l);
    return found;
  }
  std::string All() {
    std::lock_guard lock(mutex_);
    std::string all;
    for (const std::string& l : lines_) all += l + "\n";
    return all;
  }

 private:
  std::mutex mutex_;
  std::vector<std::string> lines_;
};

client::TokenSource SourceFor(const std::string& url, double wait_s) {
  client::TokenSource source;
  source.url = url;
  source.participant_id = 7;
  source.role = protocol::Role::kPublish;
  source.wait_s = wait_s;
  return source;
}

TEST(TokenRetryDelay, DoublesFromATenthToACapOfTwoSecondsWithJitterInTheUpperHalf) {
  const double expected[] = {0.1, 0.2, 0.4, 0.8, 1.6, 2.0, 2.0};
  for (int failed = 1; failed <= 7; ++failed) {
    const double d = expected[failed - 1];
    EXPECT_DOUBLE_EQ(client::TokenRetryDelay(failed, 0.0), d / 2) << failed;
    EXPECT_NEAR(client::TokenRetryDelay(failed, 0.999999), d, 1e-5) << failed;
    EXPECT_DOUBLE_EQ(client::TokenRetryDelay(failed, 0.5), 0.75 * d) << failed;
  }
  EXPECT_DOUBLE_EQ(client::TokenRetryDelay(1000, 1.0), 2.0);
}

TEST(WaitForToken, ServiceNotReadyTwiceThenATokenIsWaitedFor) {
  CapturedLog log;
  ScriptedService tokens([&](int n, httplib::Response& res) {
    if (n <= 2) return ScriptedService::Error(res, 503, kNoServer);
    tokens.Token(res);
  });
  const auto start = Clock::now();
  Result<protocol::ConnectToken> token = client::WaitForToken(SourceFor(tokens.Url(), 10));
  ASSERT_TRUE(token.ok()) << token.message();
  EXPECT_EQ(token->participant_id, 7u);
  EXPECT_EQ(token->session_name, "room");
  EXPECT_LT(SecondsSince(start), 5.0);
  const auto times = tokens.times();
  ASSERT_EQ(times.size(), 3u);
  // The backoff: at least half of 100 ms, then half of 200 ms.
  EXPECT_GE(times[1] - times[0], std::chrono::milliseconds(50));
  EXPECT_GE(times[2] - times[1], std::chrono::milliseconds(100));
  // One line for the kind of failure, not one per request; it names the URL and the reason.
  const auto lines = log.Containing("retrying");
  ASSERT_EQ(lines.size(), 1u) << log.All();
  EXPECT_NE(lines[0].find("token service at " + tokens.Url() + ": HTTP 503: " + kNoServer +
                          "; retrying for up to 10 s"),
            std::string::npos)
      << lines[0];
}

TEST(WaitForToken, AServiceThatStaysUnavailableFailsWithinTheWaitNamingUrlAndReason) {
  ScriptedService service(
      [](int, httplib::Response& res) { ScriptedService::Error(res, 503, kNoServer); });
  CapturedLog log;
  const auto start = Clock::now();
  Result<protocol::ConnectToken> token = client::WaitForToken(SourceFor(service.Url(), 1.5));
  const double took = SecondsSince(start);
  ASSERT_FALSE(token.ok());
  const auto times = service.times();
  ASSERT_FALSE(times.empty());
  const double last = std::chrono::duration<double>(times.back() - start).count();
  std::printf("gave up after %.3f s: %zu requests, the last asked %.3f s after the start\n", took,
              times.size(), last);
  EXPECT_GE(took, 1.5);
  // The wait is spent asking, never sleeping past its end: the last request goes out as it runs
  // out (1.500-1.505 s measured, at load 14 too), and then only that request's answer is waited
  // for, at most its timeout (1 s; this service answers at once: under 5 ms of the figures above).
  // 0.25 s is for a thread stalled on a loaded machine. (This was took < 1.5 + 1.0 + 1.0, "the
  // wait, one request's timeout, and slack": 2 s of room over a figure of 5 ms. With a backoff
  // sleep that ignores the deadline put in, 7 runs gave up after 1.70-2.79 s: that bound passed
  // all 7, this one fails the 5 over 1.75 s.)
  EXPECT_LT(last, 1.5 + 0.25);
  EXPECT_LT(took - last, 1.0 + 0.25);
  const std::string& m = token.message();
  EXPECT_NE(m.find("token service at " + service.Url() + ": HTTP 503: " + kNoServer),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("gave up after 1."), std::string::npos) << m;
  EXPECT_NE(m.find("start a facecast-server with --directory"), std::string::npos) << m;
  EXPECT_GE(service.times().size(), 4u);  // 0.1, 0.2, 0.4, 0.8 s apart at most: several asks.
}

TEST(WaitForToken, AForbiddenRequestFailsAtOnce) {
  ScriptedService service([](int, httplib::Response& res) {
    ScriptedService::Error(res, 403, "bearer: not the service's --auth-key");
  });
  const auto start = Clock::now();
  Result<protocol::ConnectToken> token = client::WaitForToken(SourceFor(service.Url(), 30));
  ASSERT_FALSE(token.ok());
  EXPECT_LT(SecondsSince(start), 2.0);
  EXPECT_EQ(service.times().size(), 1u);
  EXPECT_EQ(token.message(), "token service at " + service.Url() +
                                 ": HTTP 403: bearer: not the service's --auth-key");
}

TEST(WaitForToken, WaitZeroAsksOnce) {
  ScriptedService service(
      [](int, httplib::Response& res) { ScriptedService::Error(res, 503, kNoServer); });
  Result<protocol::ConnectToken> token = client::WaitForToken(SourceFor(service.Url(), 0));
  ASSERT_FALSE(token.ok());
  EXPECT_EQ(service.times().size(), 1u);
  EXPECT_NE(token.message().find("gave up after 0 s and 1 request (--token-wait 0 s)"),
            std::string::npos)
      << token.message();
}

TEST(WaitForToken, TooManyRequestsHonoursRetryAfter) {
  ScriptedService service([&](int n, httplib::Response& res) {
    if (n == 1) {
      res.set_header("Retry-After", "1");
      return ScriptedService::Error(res, 429, "slow down");
    }
    service.Token(res);
  });
  ASSERT_TRUE(client::WaitForToken(SourceFor(service.Url(), 10)).ok());
  const auto times = service.times();
  ASSERT_EQ(times.size(), 2u);
  EXPECT_GE(times[1] - times[0], std::chrono::milliseconds(990));  // Not the 50-100 ms backoff.

  // Asked to come back later than the wait allows: say so now rather than sleep in vain.
  ScriptedService later([](int, httplib::Response& res) {
    res.set_header("Retry-After", "30");
    ScriptedService::Error(res, 429, "slow down");
  });
  const auto start = Clock::now();
  Result<protocol::ConnectToken> token = client::WaitForToken(SourceFor(later.Url(), 5));
  ASSERT_FALSE(token.ok());
  EXPECT_LT(SecondsSince(start), 2.0);
  EXPECT_EQ(later.times().size(), 1u);
  EXPECT_NE(token.message().find("HTTP 429: slow down (it asks to be asked again after 30 s"),
            std::string::npos)
      << token.message();
}

// After the first token, the client's own thread asks again every 250 ms while it cannot connect
// (here: no server at the token's address), but not before a 429's Retry-After.
TEST(ClientRefetch, HonoursRetryAfter) {
  ScriptedService service([&](int n, httplib::Response& res) {
    if (n == 2) {
      res.set_header("Retry-After", "1");
      return ScriptedService::Error(res, 429, "slow down");
    }
    service.Token(res);
  });
  service.server_address = "127.0.0.1:" + std::to_string(FreePort(SOCK_DGRAM));  // Nobody.
  client::TokenSource source = SourceFor(service.Url(), 10);
  Result<std::unique_ptr<client::Client>> c = client::Client::Create({}, source);
  ASSERT_TRUE(c.ok()) << c.message();
  ASSERT_TRUE(WaitUntil([&] { return service.times().size() >= 7; }, 10000));
  (*c)->Close();
  const auto times = service.times();
  EXPECT_GE(times[1] - times[0], std::chrono::milliseconds(240));  // Not connected: asks again,
  EXPECT_GE(times[2] - times[1], std::chrono::milliseconds(990));  // but not before Retry-After,
  // then every 250 ms again: judged by the second shortest of the next four intervals, so that one
  // stall of a loaded machine cannot decide it (a client still waiting 1 s would make all four
  // over 990 ms).
  std::vector<Clock::duration> after;
  for (std::size_t i = 3; i < 7; ++i) after.push_back(times[i] - times[i - 1]);
  std::sort(after.begin(), after.end());
  auto ms = [](Clock::duration d) {
    return std::chrono::duration_cast<std::chrono::milliseconds>(d).count();
  };
  std::printf("intervals after the Retry-After: %lld %lld %lld %lld ms (sorted)\n",
              static_cast<long long>(ms(after[0])), static_cast<long long>(ms(after[1])),
              static_cast<long long>(ms(after[2])), static_cast<long long>(ms(after[3])));
  EXPECT_LT(after[1], std::chrono::milliseconds(900));
}

// The script that starts everything at once: nothing listens on the port yet when the
// participant first asks.
TEST(WaitForToken, AServiceThatStartsListeningLaterIsWaitedFor) {
  const int port = FreePort(SOCK_STREAM);
  const std::string url = "http://127.0.0.1:" + std::to_string(port) + "/v1/sessions/room/tokens";
  CapturedLog log;
  std::unique_ptr<ScriptedService> service;
  std::thread starter([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(600));
    service = std::make_unique<ScriptedService>(
        [&](int, httplib::Response& res) { service->Token(res); }, port);
  });
  Result<protocol::ConnectToken> token = client::WaitForToken(SourceFor(url, 10));
  starter.join();
  ASSERT_TRUE(token.ok()) << token.message();
  const auto lines = log.Containing("cannot connect");
  ASSERT_EQ(lines.size(), 1u) << log.All();
  EXPECT_NE(lines[0].find("token service at " + url + ": cannot connect"), std::string::npos);
}

// A service that accepts connections but never answers (the kernel's backlog accepts them).
TEST(WaitForToken, NoAnswerIsRetriedUntilTheWaitEnds) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(fd, 16), 0);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  client::TokenSource source = SourceFor(
      "http://127.0.0.1:" + std::to_string(ntohs(a.sin_port)) + "/v1/sessions/room/tokens", 1.0);
  source.timeout_ms = 300;
  const auto start = Clock::now();
  Result<protocol::ConnectToken> token = client::WaitForToken(source);
  const double took = SecondsSince(start);
  ::close(fd);
  ASSERT_FALSE(token.ok());
  EXPECT_GE(took, 1.0);
  EXPECT_LT(took, 1.0 + 0.3 + 1.0);
  EXPECT_NE(token.message().find("no answer within 300 ms"), std::string::npos) << token.message();
  EXPECT_NE(token.message().find("check the URL's host and port"), std::string::npos);
}

// A folder of the test's own for the tools' files and logs.
class ToolTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("facecast_token_wait_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// The real tool: `publish --token-url` against the scripted service and a real facecast-server.
class PublishTokenWait : public ToolTest {
 protected:
  void SetUp() override {
    ToolTest::SetUp();
    csv_ = dir_ / "curves.csv";
    std::ofstream(csv_) << "t,x.jawOpen\n0,0\n0.5,1\n1,0\n";
  }
  std::string Publish(const std::string& url, const std::string& extra) const {
    return Bin("facecast-capture") + " publish --token-url " + url + " --participant 1 --play " +
           csv_.string() + " --quiet " + extra;
  }
  fs::path csv_;
};

TEST_F(PublishTokenWait, ConnectsOnceTheServiceHasAServer) {
  ScriptedService service([&](int n, httplib::Response& res) {
    if (n <= 2) return ScriptedService::Error(res, 503, kNoServer);
    service.Token(res);
  });
  const int port = FreePort(SOCK_DGRAM);
  service.server_address = "127.0.0.1:" + std::to_string(port);
  ASSERT_TRUE(protocol::WriteKeyFile(dir_ / "server.key", service.key()).ok());
  Child server({Bin("facecast-server"), "--listen", service.server_address, "--key",
                (dir_ / "server.key").string(), "--stats-interval-s", "0"},
               dir_ / "server.log");
  std::string out;
  EXPECT_EQ(Shell(Publish(service.Url(), ""), &out), 0) << out;  // The recording's 1 s.
  EXPECT_NE(out.find("HTTP 503: " + std::string(kNoServer) + "; retrying for up to 10 s"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("connected to " + service.server_address + " at "), std::string::npos) << out;
  EXPECT_EQ(service.times().size(), 3u);
}

TEST_F(PublishTokenWait, ExitsWithTheReasonWhenTheWaitRunsOut) {
  ScriptedService service(
      [](int, httplib::Response& res) { ScriptedService::Error(res, 503, kNoServer); });
  std::string out;
  auto start = Clock::now();
  EXPECT_EQ(Shell(Publish(service.Url(), "--token-wait 1.5"), &out), 1) << out;
  EXPECT_GE(SecondsSince(start), 1.5);
  EXPECT_LT(SecondsSince(start), 1.5 + 1.0 + 2.0) << out;
  EXPECT_NE(out.find("publish: token service at " + service.Url() + ": HTTP 503: " + kNoServer),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("(--token-wait 1.5 s)"), std::string::npos) << out;

  // --seconds bounds the wait too.
  start = Clock::now();
  EXPECT_EQ(Shell(Publish(service.Url(), "--seconds 1"), &out), 1) << out;
  EXPECT_LT(SecondsSince(start), 1.0 + 1.0 + 2.0) << out;
  EXPECT_NE(out.find("(--token-wait 1 s)"), std::string::npos) << out;
}

TEST_F(PublishTokenWait, AForbiddenRequestExitsAtOnce) {
  ScriptedService service([](int, httplib::Response& res) {
    ScriptedService::Error(res, 403, "bearer: not the service's --auth-key");
  });
  std::string out;
  const auto start = Clock::now();
  EXPECT_EQ(Shell(Publish(service.Url(), "--token-wait 30"), &out), 1) << out;
  EXPECT_LT(SecondsSince(start), 5.0) << out;
  EXPECT_NE(out.find("HTTP 403: bearer: not the service's --auth-key"), std::string::npos) << out;
  EXPECT_EQ(out.find("retrying"), std::string::npos) << out;
  EXPECT_EQ(service.times().size(), 1u);
}

// The real thing: Redis and the token service up, no facecast-server registered yet; the
// participant is started first, the server a moment later.
TEST_F(PublishTokenWait, RealTokenServiceBeforeAnyServerRegistered) {
  Cluster cluster("facecast_token_wait_cluster", 0);
  if (!cluster.Ready()) return;
  const fs::path log = dir_ / "publish.log";
  Child publish({Bin("facecast-capture"), "publish", "--token-url", cluster.TokenUrl("early"),
                 "--participant", "1", "--play", csv_.string(), "--quiet"},
                log);
  EXPECT_TRUE(WaitUntil([&] { return ReadText(log).find("retrying") != std::string::npos; }, 5000))
      << ReadText(log);
  cluster.StartServer();
  const int status = publish.Wait(20000);
  const std::string text = ReadText(log);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << text;
  EXPECT_NE(text.find("HTTP 503: " + std::string(kNoServer) + "; retrying for up to 10 s"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("connected to " + cluster.address(0) + " at "), std::string::npos) << text;
}

// The live participant (`facecast-capture run`) and a bridge (`facecast-bridge vrchat-out`) wait
// for the token service as publish does: the real service started after the tool (its first asks
// find nothing listening), and one that never starts (the tool gives up after --token-wait,
// naming the URL, the wait and what to check).
class ToolTokenWait : public ToolTest {
 protected:
  // `run`'s arguments: a strain model trained here on the simulated headset, the committed face,
  // the synthetic camera; nobody sends strain (the session is what is tested).
  std::vector<std::string> Run(const std::string& url, const std::string& participant,
                               const std::vector<std::string>& extra) {
    const fs::path model = dir_ / "user.model";
    if (!fs::exists(model)) {
      const std::string capture = Bin("facecast-capture");
      std::string out;
      EXPECT_EQ(Shell(capture + " simulate --out " + (dir_ / "w0").string() +
                          " --subject 0 --wearing 0 --duration 60",
                      &out),
                0)
          << out;
      EXPECT_EQ(Shell(capture + " train --recording " + (dir_ / "w0/performance.csv").string() +
                          " --reference " + (dir_ / "w0/sequence.csv").string() + " --out " +
                          model.string(),
                      &out),
                0)
          << out;
    }
    const char* source = std::getenv("FACECAST_SOURCE_DIR");
    const fs::path face = fs::path(source ? source : ".") / "assets/face/facecast_face.fcface";
    std::vector<std::string> args = {
        Bin("facecast-capture"),
        "run",
        "--model",
        model.string(),
        "--face",
        face.string(),
        "--token-url",
        url,
        "--participant",
        participant,
        "--strain",
        "udp://127.0.0.1:" + std::to_string(FreePort(SOCK_DGRAM)),
        "--rgbd",
        "synthetic:7@127.0.0.1:" + std::to_string(FreePort(SOCK_DGRAM)),
        "--no-landmarks"};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
  static std::vector<std::string> Bridge(const std::string& url, const std::string& participant,
                                         const std::vector<std::string>& extra) {
    std::vector<std::string> args = {Bin("facecast-bridge"),
                                     "vrchat-out",
                                     "--token-url",
                                     url,
                                     "--token-participant",
                                     participant,
                                     "--to",
                                     "127.0.0.1:" + std::to_string(FreePort(SOCK_DGRAM))};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
  static std::string Joined(const std::vector<std::string>& args) {
    std::string line;
    for (const std::string& a : args) line += (line.empty() ? "" : " ") + a;
    return line;
  }
  // The tool started first, the real token service once the tool has found nothing listening:
  // the tool joins (the server logs it) and said that it waited. Returns the tool's output, and
  // its exit status after a SIGINT once it joined.
  std::string StartsLate(const std::string& what, const std::vector<std::string>& args,
                         const std::string& joined, Cluster& cluster, int* status) {
    const fs::path log = dir_ / (what + ".log");
    Child tool(args, log);
    EXPECT_TRUE(
        WaitUntil([&] { return ReadText(log).find("cannot connect") != std::string::npos; }, 30000))
        << ReadText(log);
    EXPECT_FALSE(cluster.TokenServiceListens(0));
    cluster.StartTokenService();
    const fs::path server_log = cluster.server(0).log();
    EXPECT_TRUE(
        WaitUntil([&] { return ReadText(server_log).find(joined) != std::string::npos; }, 20000))
        << "server: " << ReadText(server_log) << "\n"
        << what << ": " << ReadText(log);
    tool.Signal(SIGINT);  // SIGINT leaves cleanly.
    *status = tool.Wait(20000);
    std::string text = ReadText(log);  // Returned: moved, not copied.
    EXPECT_NE(text.find("token service at " + cluster.TokenUrl(what) +
                        ": cannot connect (nothing listens there yet, or the host is "
                        "unreachable); retrying for up to 10 s"),
              std::string::npos)
        << text;
    EXPECT_TRUE(WIFEXITED(*status)) << text;
    return text;
  }
  // No token service ever: the tool exits 1 after --token-wait 1 with the URL, the wait and
  // what to check.
  static void NeverStarts(const std::vector<std::string>& args, const std::string& url,
                          const std::string& program) {
    std::string out;
    const auto start = Clock::now();
    EXPECT_EQ(Shell(Joined(args), &out), 1) << out;
    EXPECT_GE(SecondsSince(start), 1.0) << out;
    EXPECT_NE(out.find(program + ": token service at " + url + ": cannot connect"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("gave up after 1"), std::string::npos) << out;
    EXPECT_NE(out.find("(--token-wait 1 s): is facecast-token serve running there? Check the "
                       "URL's host and port"),
              std::string::npos)
        << out;
  }
};

// Ctrl-C while the tool waits for its first token: it stops asking at once (not after the
// --token-wait of 60 s) and says so, and exits 1 as it does whenever it leaves without having
// published or connected (before, `run` waited the 60 s out; publish and the bridges died of the
// signal, without a word). A real SIGINT to the real process, whose asks find nothing listening.
TEST_F(ToolTokenWait, CtrlCStopsTheWaitForTheTokenPromptly) {
  const fs::path csv = dir_ / "curves.csv";
  std::ofstream(csv) << "t,x.jawOpen\n0,0\n0.5,1\n1,0\n";
  for (const std::string what : {"run", "publish", "bridge"}) {
    const std::string url = "http://127.0.0.1:" + std::to_string(FreePort(SOCK_STREAM)) +
                            "/v1/sessions/" + what + "/tokens";
    std::vector<std::string> args = {Bin("facecast-capture"),
                                     "publish",
                                     "--token-url",
                                     url,
                                     "--participant",
                                     "1",
                                     "--play",
                                     csv.string(),
                                     "--quiet",
                                     "--token-wait",
                                     "60"};
    if (what == "run") args = Run(url, "1", {"--token-wait", "60", "--quiet"});
    if (what == "bridge") args = Bridge(url, "5", {"--token-wait", "60"});
    const fs::path log = dir_ / (what + "_interrupted.log");
    Child tool(args, log);
    ASSERT_TRUE(
        WaitUntil([&] { return ReadText(log).find("cannot connect") != std::string::npos; }, 30000))
        << ReadText(log);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // Well into the retries.
    const auto signalled = Clock::now();
    tool.Signal(SIGINT);
    const int status = tool.Wait(20000);
    const double took = SecondsSince(signalled);
    const std::string text = ReadText(log);
    std::printf("%s: exited %.3f s after the SIGINT\n", what.c_str(), took);
    // The wait's pauses are sliced at 50 ms and nothing listens (each ask fails at once): well
    // under a second here; 5 s against the 60 s it waited before, for a loaded machine.
    EXPECT_LT(took, 5.0) << text;
    ASSERT_TRUE(WIFEXITED(status)) << text;
    EXPECT_EQ(WEXITSTATUS(status), 1) << text;
    const std::string program = what == "bridge" ? "facecast-bridge vrchat-out"
                                : what == "run"  ? "facecast-capture run"
                                                 : "publish";
    EXPECT_NE(text.find(program + ": token service at " + url +
                        ": interrupted while waiting for the first token ("),
              std::string::npos)
        << text;
    EXPECT_NE(text.find("; the last: cannot connect"), std::string::npos) << text;
  }
}

TEST_F(ToolTokenWait, RunJoinsWhenTheTokenServiceStartsAfterIt) {
  Cluster cluster("facecast_token_wait_run", 1, 3000, false);
  if (!cluster.Ready()) return;
  int status = -1;
  const std::string out = StartsLate("run", Run(cluster.TokenUrl("run"), "1", {"--seconds", "30"}),
                                     "participant 1 joined session 'run' (", cluster, &status);
  EXPECT_NE(out.find("run: connected participant 1"), std::string::npos) << out;
  // Nobody sent strain, so nothing was published: `run` says so in its summary and exit code.
  EXPECT_NE(out.find("published 0 frames"), std::string::npos) << out;
  EXPECT_EQ(WEXITSTATUS(status), 1) << out;
}

TEST_F(ToolTokenWait, RunGivesUpNamingTheUrlAndTheWaitWhenNoServiceStarts) {
  const std::string url =
      "http://127.0.0.1:" + std::to_string(FreePort(SOCK_STREAM)) + "/v1/sessions/run/tokens";
  NeverStarts(Run(url, "1", {"--token-wait", "1", "--quiet"}), url, "facecast-capture run");
}

TEST_F(ToolTokenWait, BridgeJoinsWhenTheTokenServiceStartsAfterIt) {
  Cluster cluster("facecast_token_wait_bridge", 1, 3000, false);
  if (!cluster.Ready()) return;
  int status = -1;
  const std::string out =
      StartsLate("bridge", Bridge(cluster.TokenUrl("bridge"), "5", {"--seconds", "30"}),
                 "participant 5 joined session 'bridge' (", cluster, &status);
  EXPECT_NE(out.find("facecast-bridge vrchat-out: connected as participant 5"), std::string::npos)
      << out;
  EXPECT_EQ(WEXITSTATUS(status), 0) << out;
}

TEST_F(ToolTokenWait, BridgeGivesUpNamingTheUrlAndTheWaitWhenNoServiceStarts) {
  const std::string url =
      "http://127.0.0.1:" + std::to_string(FreePort(SOCK_STREAM)) + "/v1/sessions/bridge/tokens";
  NeverStarts(Bridge(url, "5", {"--token-wait", "1"}), url, "facecast-bridge vrchat-out");
}

// The viewer waits as the other tools do: its session for token_wait_s, the program for
// --token-wait (under a private X display: the window opens first).
TEST(ViewerTokenWait, TheSessionAndTheProgramGiveUpAfterTheirWait) {
  ScriptedService service(
      [](int, httplib::Response& res) { ScriptedService::Error(res, 503, kNoServer); });
  viewer::SessionSubscriptionOptions options;
  options.token_url = service.Url();
  options.participant = 41;
  options.token_wait_s = 0.5;
  const auto start = Clock::now();
  Result<std::unique_ptr<viewer::SessionSubscription>> session =
      viewer::SessionSubscription::Open(options);
  ASSERT_FALSE(session.ok());
  EXPECT_GE(SecondsSince(start), 0.5);
  EXPECT_NE(session.message().find("(--token-wait 0.5 s)"), std::string::npos) << session.message();

  std::string out;
  if (Shell("command -v xvfb-run", &out) != 0) GTEST_SKIP() << "xvfb-run is not installed";
  EXPECT_EQ(Shell("xvfb-run -a " + Bin("facecast-viewer") + " --token-url " + service.Url() +
                      " --participant 41 --token-wait 0.7 --frames 1 --hidden",
                  &out),
            1)
      << out;
  EXPECT_NE(out.find("token service at " + service.Url() + ": HTTP 503: " + kNoServer +
                     "; retrying for up to 0.7 s"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("(--token-wait 0.7 s)"), std::string::npos) << out;
}

// The viewer's session names the server it is on: after a drain moved it, the new one.
TEST(ViewerFailover, TheSessionNamesTheServerItMovedToAfterADrain) {
  Cluster cluster("facecast_token_wait_viewer", 2);
  if (!cluster.Ready()) return;
  CapturedLog log;
  viewer::SessionSubscriptionOptions options;
  options.token_url = cluster.TokenUrl("moving");
  options.participant = 40;
  Result<std::unique_ptr<viewer::SessionSubscription>> session =
      viewer::SessionSubscription::Open(options);
  ASSERT_TRUE(session.ok()) << session.message();
  viewer::ParticipantRoster roster(1);
  auto poll_until = [&](const std::function<bool()>& done) {
    return WaitUntil(
        [&] {
          (*session)->Poll(client::Client::NowUs(), &roster);
          return done();
        },
        10000);
  };
  ASSERT_TRUE(poll_until([&] { return (*session)->connected(); })) << log.All();
  const std::string first = cluster.ServerOf("moving");
  ASSERT_GE(cluster.IndexOf(first), 0);
  EXPECT_EQ((*session)->server(), first);
  EXPECT_EQ(log.Containing("connected to " + first + " as participant 40").size(), 1u) << log.All();

  cluster.server(cluster.IndexOf(first)).Signal(SIGTERM);  // Drain: the viewer must move.
  const std::string second = cluster.address(1 - cluster.IndexOf(first));
  ASSERT_TRUE(poll_until([&] { return (*session)->connected() && (*session)->server() == second; }))
      << log.All();
  EXPECT_EQ(cluster.ServerOf("moving"), second);
  EXPECT_EQ(log.Containing("session moved from " + first + " to " + second).size(), 1u)
      << log.All();
  EXPECT_EQ(log.Containing("connected to " + second + " as participant 40").size(), 1u)
      << log.All();
}

}  // namespace
}  // namespace facecast::testing
