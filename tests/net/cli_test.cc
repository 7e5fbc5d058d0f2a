// The three executables as a user runs them: key generation, a config
// file plus flags, tokens, loadgen against a real facecast-server process, metrics over HTTP,
// SIGTERM.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "../support/test_process.h"

namespace {

namespace fs = std::filesystem;

using facecast::test_support::Bin;
using facecast::test_support::FreePort;
using facecast::test_support::Shell;

std::string HttpGet(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    return "connect failed: " + why;
  }
  const char req[] = "GET /metrics HTTP/1.0\r\n\r\n";
  (void)::write(fd, req, sizeof req - 1);
  std::string body;
  char buf[4096];
  ssize_t n;
  while ((n = ::read(fd, buf, sizeof buf)) > 0) body.append(buf, static_cast<std::size_t>(n));
  ::close(fd);
  return body;
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("facecast_cli_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(Cli, EveryToolHasHelp) {
  for (const char* tool : {"facecast-server", "facecast-token", "facecast-loadgen"}) {
    std::string out;
    EXPECT_EQ(Shell(Bin(tool) + " --help", &out, false), 0) << tool;
    EXPECT_NE(out.find("Usage"), std::string::npos) << out;
    EXPECT_NE(out.find("--"), std::string::npos);
  }
}

TEST_F(Cli, BadInputIsRejectedWithAClearMessage) {
  std::string out;
  const std::string key = (dir_ / "k.key").string();
  ASSERT_EQ(Shell(Bin("facecast-token") + " --generate-key " + key, &out), 0) << out;
  // A config file error names the file and line.
  const fs::path config = dir_ / "bad.conf";
  std::ofstream(config) << "# comment\nmax-participants = 8\nmax-sessions = lots\n";
  EXPECT_EQ(Shell(Bin("facecast-server") + " --key " + key + " --config " + config.string(), &out),
            2);
  EXPECT_NE(out.find("bad.conf:3: max-sessions: expected an integer"), std::string::npos) << out;
  // A key readable by others is refused.
  ::chmod(key.c_str(), 0644);
  EXPECT_EQ(Shell(Bin("facecast-server") + " --listen 127.0.0.1:0 --key " + key, &out), 1);
  EXPECT_NE(out.find("readable by group or others"), std::string::npos) << out;
  ::chmod(key.c_str(), 0600);
  EXPECT_EQ(Shell(Bin("facecast-token") + " --key " + key +
                      " --server 127.0.0.1:1 --session s1 --participant 1 --role speaker --out x",
                  &out),
            2);
  EXPECT_NE(out.find("--role"), std::string::npos) << out;
  EXPECT_EQ(Shell(Bin("facecast-loadgen") + " --server 10.0.0.1:40000 --key " + key +
                      " --sessions 1 --participants 2 --rate 10 --seconds 1",
                  &out),
            2);
  EXPECT_NE(out.find("loopback"), std::string::npos) << out;
}

TEST_F(Cli, ServerTokensLoadgenMetricsAndGracefulStop) {
  std::string out;
  const std::string key = (dir_ / "server.key").string();
  ASSERT_EQ(Shell(Bin("facecast-server") + " --generate-key " + key, &out), 0) << out;
  struct stat st {};
  ASSERT_EQ(::stat(key.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);

  const int port = FreePort(SOCK_DGRAM), metrics = FreePort(SOCK_STREAM);
  const fs::path config = dir_ / "server.conf";
  std::ofstream(config) << "# facecast-server config\nlisten = 127.0.0.1:1\nmax-sessions = 8\n"
                           "max-participants = 4\nstats-interval-s = 1\n";
  const std::string listen = "127.0.0.1:" + std::to_string(port);
  const std::string log = (dir_ / "server.log").string();
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 2);
    const std::string server = Bin("facecast-server");
    const std::string m = "127.0.0.1:" + std::to_string(metrics);
    // --listen on the command line overrides the config file's.
    ::execl(server.c_str(), server.c_str(), "--listen", listen.c_str(), "--key", key.c_str(),
            "--metrics", m.c_str(), "--config", config.c_str(), static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));

  const std::string token = (dir_ / "p1.token").string();
  ASSERT_EQ(Shell(Bin("facecast-token") + " --key " + key + " --server " + listen +
                      " --session demo --participant 1 --role publish --ttl 60 --out " + token,
                  &out),
            0)
      << out;
  EXPECT_EQ(fs::file_size(token), 448u);

  ASSERT_EQ(Shell(Bin("facecast-loadgen") + " --server " + listen + " --key " + key +
                      " --sessions 2 --participants 3 --rate 50 --seconds 1",
                  &out, false),
            0)
      << out;
  std::printf("%s", out.c_str());
  const auto at = out.find("delivered ratio");
  ASSERT_NE(at, std::string::npos);
  const double ratio = std::atof(out.c_str() + at + 15);
  EXPECT_GE(ratio, 0.99);
  EXPECT_LE(ratio, 1.0);
  EXPECT_NE(out.find("latency p999"), std::string::npos);

  // A session larger than max-participants (from the config file) is refused.
  EXPECT_EQ(Shell(Bin("facecast-loadgen") + " --server " + listen + " --key " + key +
                      " --sessions 1 --participants 5 --rate 10 --seconds 1",
                  &out, false),
            1);

  const std::string text = HttpGet(metrics);
  EXPECT_NE(text.find("200 OK"), std::string::npos) << text;
  const auto relayed = text.find("\nfacecast_frames_relayed_total ");
  ASSERT_NE(relayed, std::string::npos) << text;
  EXPECT_GT(std::atoll(text.c_str() + relayed + 31),
            250);  // 2 x 3 x 50 Hz x 1 s x 2 others, most of it.
  EXPECT_NE(text.find("facecast_relay_latency_us_bucket{le=\"+Inf\"}"), std::string::npos);

  ASSERT_EQ(::kill(pid, SIGTERM), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  std::ifstream in(log);
  std::stringstream s;
  s << in.rdbuf();
  EXPECT_NE(s.str().find("stopping"), std::string::npos) << s.str();
  EXPECT_NE(s.str().find("stats:"), std::string::npos) << s.str();
  // The start-up line names the bind and metrics addresses and the key by its fingerprint.
  EXPECT_NE(s.str().find("serving on UDP " + listen), std::string::npos) << s.str();
  EXPECT_NE(s.str().find("metrics http://127.0.0.1:" + std::to_string(metrics) + "/metrics"),
            std::string::npos)
      << s.str();
  EXPECT_NE(s.str().find("key " + key + " (fingerprint "), std::string::npos) << s.str();
}

// A number after `label` in `text` (the loadgen's summary lines, the metrics' samples); -1 if
// absent.
double ValueAfter(const std::string& text, const std::string& label) {
  const auto at = text.find(label);
  return at == std::string::npos ? -1 : std::atof(text.c_str() + at + label.size());
}

// The load generator's own counts against the server's: every frame it says it published is a
// frame the server received, every delivery the server relayed reached a participant; with two
// relay threads and two publishing threads, so sessions are split on both sides.
TEST_F(Cli, LoadgenCountsMatchTheServerMetricsWithTwoRelayThreads) {
  std::string out;
  const std::string key = (dir_ / "server.key").string();
  ASSERT_EQ(Shell(Bin("facecast-server") + " --generate-key " + key, &out), 0) << out;
  const int port = FreePort(SOCK_DGRAM), metrics = FreePort(SOCK_STREAM);
  const std::string listen = "127.0.0.1:" + std::to_string(port);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = ::open("/dev/null", O_WRONLY);
    ::dup2(fd, 2);
    const std::string server = Bin("facecast-server");
    const std::string m = "127.0.0.1:" + std::to_string(metrics);
    ::execl(server.c_str(), server.c_str(), "--listen", listen.c_str(), "--key", key.c_str(),
            "--metrics", m.c_str(), "--threads", "2", static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_EQ(Shell(Bin("facecast-loadgen") + " --server " + listen + " --key " + key +
                      " --sessions 4 --participants 3 --rate 50 --seconds 1 --threads 2",
                  &out, false),
            0)
      << out;
  std::printf("%s", out.c_str());
  const double published = ValueAfter(out, "frames published");
  const double expected = ValueAfter(out, "deliveries expected");
  const double received = ValueAfter(out, "deliveries received");
  EXPECT_GT(published, 4 * 3 * 50 * 0.9);
  EXPECT_EQ(expected, 2 * published);
  EXPECT_NE(out.find("2 threads"), std::string::npos) << out;
  EXPECT_NE(out.find("offered"), std::string::npos) << out;
  const std::string text = HttpGet(metrics);
  const double frames_in = ValueAfter(text, "\nfacecast_frames_received_total ");
  const double relayed = ValueAfter(text, "\nfacecast_frames_relayed_total ");
  EXPECT_EQ(frames_in, published) << text;
  EXPECT_EQ(relayed, expected) << text;
  EXPECT_LE(received, relayed);
  EXPECT_GE(received, 0.99 * relayed);
  EXPECT_NE(text.find("facecast_participants 12"), std::string::npos) << text;
  ASSERT_EQ(::kill(pid, SIGTERM), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

}  // namespace

namespace {

// Every tool that connects says why it cannot (here publish, and the token issuer).
TEST_F(Cli, PublishAndTokenSayWhyTheyCannotConnect) {
  std::string out;
  const std::string key = (dir_ / "k.key").string();
  ASSERT_EQ(Shell(Bin("facecast-server") + " --generate-key " + key, &out), 0) << out;
  // A placeholder copied literally from the docs is refused when the token is made.
  EXPECT_NE(Shell(Bin("facecast-token") + " --key " + key +
                      " --server HOST:41700 --session s --participant 1 --role publish --out " +
                      (dir_ / "x.token").string(),
                  &out),
            0);
  EXPECT_NE(out.find("expected HOST:PORT"), std::string::npos) << out;
  EXPECT_NE(out.find("'HOST:41700'"), std::string::npos) << out;

  // Nobody listens on this port: no answer, ever.
  const std::string silent = "127.0.0.1:" + std::to_string(FreePort(SOCK_DGRAM));
  const std::string publish_token = (dir_ / "pub.token").string();
  const std::string subscribe_token = (dir_ / "sub.token").string();
  for (const auto& [path, role] :
       {std::pair{publish_token, "publish"}, std::pair{subscribe_token, "subscribe"}}) {
    ASSERT_EQ(Shell(Bin("facecast-token") + " --key " + key + " --server " + silent +
                        " --session s --participant 1 --role " + role + " --out " + path,
                    &out),
              0)
        << out;
  }
  const std::string curves = (dir_ / "c.csv").string();
  std::ofstream(curves) << "t,x.jawOpen\n0,0\n1,1\n";
  const std::string publish = Bin("facecast-capture") + " publish --play " + curves;

  EXPECT_EQ(Shell(publish + " --token " + subscribe_token, &out), 2) << out;
  EXPECT_NE(out.find("this token is for role subscribe; publish needs a publish token"),
            std::string::npos)
      << out;

  EXPECT_EQ(Shell(publish + " --token " + publish_token + " --seconds 4", &out), 1) << out;
  EXPECT_NE(out.find("no answer from " + silent + " after 3.0 s"), std::string::npos) << out;
  EXPECT_NE(out.find("was the token made with the server's key"), std::string::npos) << out;
  EXPECT_NE(out.find("not connected within --seconds 4"), std::string::npos) << out;
  EXPECT_EQ(out.find("while not connected"), std::string::npos) << out;  // Nothing was published.
}

}  // namespace
