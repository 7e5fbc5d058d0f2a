// facecast-viewer in a live session on loopback: a real facecast server (in process, 127.0.0.1),
// two publishing participants through the client library, and the viewer as a subscribe-only member
// under a private Xvfb. The viewer must show one avatar per publisher, follow their frames through
// the jitter buffer (jawOpen of the one who publishes it), and drop the one who leaves.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>

#include "facecast/client/client.h"
#include "facecast/protocol/token.h"
#include "facecast/server/server.h"
#include "facecast/shared/channels.h"
#include "facecast/viewer/screenshot.h"
#include "test_gltf.h"
#include "xvfb.h"

namespace facecast::viewer {
namespace {

protocol::ConnectToken Token(const protocol::Key& key, const std::string& address, std::uint32_t id,
                             protocol::Role role) {
  protocol::TokenRequest request;
  request.server_address = address;
  request.session_name = "viewer-test";
  request.participant_id = id;
  request.role = role;
  request.ttl_s = 600;
  Result<protocol::ConnectToken> token =
      protocol::IssueToken(request, key, protocol::UnixNowSeconds());
  EXPECT_TRUE(token.ok()) << token.message();
  return *token;
}

std::unique_ptr<client::Client> Connect(const protocol::ConnectToken& token) {
  client::EngineOptions options;
  options.token = token;
  Result<std::unique_ptr<client::Client>> c = client::Client::Create(options);
  EXPECT_TRUE(c.ok()) << c.message();
  return c.ok() ? std::move(c).value() : nullptr;
}

bool WaitFor(const std::function<bool()>& condition, int timeout_ms) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return condition();
}

// Red rows and columns of a screenshot (the face plane is red), per half-open x range.
struct Extent {
  int x0 = 1 << 30, x1 = -1, y0 = 1 << 30, y1 = -1;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
};
Extent RedExtent(const RgbImage& image, int from_x, int to_x) {
  Extent e;
  for (int y = 0; y < image.height; ++y) {
    for (int x = from_x; x < to_x; ++x) {
      const std::uint8_t* p = image.At(x, y);
      if (p[0] > 60 && p[0] > 2 * p[1] + 20 && p[0] > 2 * p[2] + 20) {
        e.x0 = std::min(e.x0, x);
        e.x1 = std::max(e.x1, x);
        e.y0 = std::min(e.y0, y);
        e.y1 = std::max(e.y1, y);
      }
    }
  }
  return e;
}

// A real facecast server on 127.0.0.1 in this process, stopped when the test ends.
struct LocalServer {
  protocol::Key key = protocol::RandomKey();
  std::unique_ptr<server::Server> srv;
  std::thread thread;
  std::string address;
  std::string error;

  bool Start() {
    server::Config config;
    config.listen = "127.0.0.1:0";
    config.key_file = "(in memory)";
    config.stats_interval_s = 0;
    Result<std::unique_ptr<server::Server>> created = server::Server::Create(config, key);
    if (!created.ok()) {
      error = created.message();
      return false;
    }
    srv = std::move(created).value();
    thread = std::thread([this] { srv->Run(false); });
    address = "127.0.0.1:" + std::to_string(srv->port());
    return true;
  }
  ~LocalServer() {
    if (!srv) return;
    srv->Stop();
    thread.join();
  }
};

// Every test here runs the viewer under its own Xvfb, with libsodium ready for tokens.
class ViewerSession : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string why;
    xvfb_ = testing::Xvfb::Start(&why);
    ASSERT_NE(xvfb_, nullptr) << why;
    ASSERT_TRUE(protocol::InitCrypto());
  }
  std::unique_ptr<testing::Xvfb> xvfb_;
};

TEST_F(ViewerSession, ShowsOneAvatarPerPublisherFollowsFramesAndDropsWhoLeaves) {
  LocalServer local;
  ASSERT_TRUE(local.Start()) << local.error;
  const protocol::Key& key = local.key;
  const std::string& address = local.address;

  // Two publishers: 7 opens the jaw, 8 keeps it closed.
  std::unique_ptr<client::Client> a = Connect(Token(key, address, 7, protocol::Role::kPublish));
  std::unique_ptr<client::Client> b = Connect(Token(key, address, 8, protocol::Role::kPublish));
  ASSERT_TRUE(a && b);
  ASSERT_TRUE(WaitFor(
      [&] {
        return a->state() == client::State::kConnected && b->state() == client::State::kConnected;
      },
      5000));
  std::atomic<bool> publishing{true};
  std::atomic<bool> b_publishing{true};
  std::atomic<bool> a_turned{false};  // Participant 7 turns 45 degrees to their left.
  std::thread publisher([&] {
    std::uint32_t sequence = 0;
    while (publishing) {
      Frame frame;
      frame.sequence = sequence++;
      frame.capture_time_us = client::Client::NowUs();
      frame.weights[static_cast<std::size_t>(*ChannelIndex("jawOpen"))] = 1.0f;
      if (a_turned) frame.head.rotation_wxyz = {0.9238795f, 0.0f, 0.3826834f, 0.0f};
      a->Publish(frame);
      frame.weights.fill(0.0f);
      if (b_publishing) b->Publish(frame);
      std::this_thread::sleep_for(std::chrono::milliseconds(16));
    }
  });

  const auto token_path = testing::WriteTemp("viewer.token", "");
  ASSERT_TRUE(
      protocol::WriteTokenFile(token_path, Token(key, address, 100, protocol::Role::kSubscribe))
          .ok());
  const auto plane = testing::WriteTemp("session_plane.glb", testing::FacePlane::Build().ToGlb());
  const auto both_png = testing::WriteTemp("session_both.png", "");
  const auto one_png = testing::WriteTemp("session_one.png", "");
  const char* bin = std::getenv("FACECAST_BIN_DIR");
  const std::string viewer = std::string(bin ? bin : ".") + "/facecast-viewer";

  // Run 1: both publishers, a screenshot after 2 s.
  auto run_viewer = [&](const std::filesystem::path& png, int frames, std::string* output,
                        std::mutex* mutex) {
    const std::string command = viewer + " --server " + address + " --token " +
                                token_path.string() + " --avatar " + plane.string() +
                                " --size 640x360 --msaa 0 --fps 30 --stats --frames " +
                                std::to_string(frames) + " --screenshot " + png.string() + " 2>&1";
    FILE* pipe = ::popen(command.c_str(), "r");
    if (!pipe) return -1;
    std::array<char, 256> buffer;
    while (std::fgets(buffer.data(), buffer.size(), pipe)) {
      std::lock_guard<std::mutex> lock(*mutex);
      output->append(buffer.data());
    }
    const int status = ::pclose(pipe);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  std::mutex mutex;
  std::string output;
  ASSERT_EQ(run_viewer(both_png, 60, &output, &mutex), 0) << output;
  EXPECT_NE(output.find("participant 7 joined"), std::string::npos) << output;
  EXPECT_NE(output.find("participant 8 joined"), std::string::npos) << output;
  EXPECT_NE(output.find("2 avatar(s)"), std::string::npos) << output;
  // --stats: each participant's line once a second, from real frames.
  EXPECT_NE(output.find("stats: participant 7: latency "), std::string::npos) << output;
  EXPECT_NE(output.find("stats: participant 8: latency "), std::string::npos) << output;
  EXPECT_NE(output.find("loss 0%, confidence 1.00"), std::string::npos) << output;
  Result<RgbImage> both = ReadPng(both_png);
  ASSERT_TRUE(both.ok()) << both.message();
  const Extent left = RedExtent(*both, 0, 320);
  const Extent right = RedExtent(*both, 320, 640);
  ASSERT_GT(left.width(), 20);
  ASSERT_GT(right.width(), 20);
  // One of the two has its jaw open: its lower edge reaches 1.25 times as far (the plane's jawOpen
  // target moves the lower half down by a quarter of the height).
  const double ratio = static_cast<double>(std::max(left.height(), right.height())) /
                       std::min(left.height(), right.height());
  EXPECT_NEAR(ratio, 1.25, 0.06) << left.height() << " vs " << right.height();

  // Run 2: participant 8 leaves while the viewer watches; at the end one avatar, centred, jaw open.
  output.clear();
  std::thread leaver([&] {
    WaitFor(
        [&] {
          std::lock_guard<std::mutex> lock(mutex);
          return output.find("participant 8 joined") != std::string::npos;
        },
        10000);
    b_publishing = false;
    b->Close();
  });
  const int exit_code = run_viewer(one_png, 120, &output, &mutex);
  leaver.join();
  ASSERT_EQ(exit_code, 0) << output;
  EXPECT_NE(output.find("participant 8 left"), std::string::npos) << output;
  EXPECT_NE(output.find("1 avatar(s)"), std::string::npos) << output;
  Result<RgbImage> one = ReadPng(one_png);
  ASSERT_TRUE(one.ok()) << one.message();
  const Extent single = RedExtent(*one, 0, 640);
  ASSERT_GT(single.width(), 20);
  EXPECT_NEAR((single.x0 + single.x1) / 2.0, 320.0, 6.0);
  // Height 1.25 (jaw open) over width 1.1 (the undriven MouthWide target keeps its default 0.5,
  // widening the lower half by 10 %).
  EXPECT_NEAR(static_cast<double>(single.height()) / single.width(), 1.25 / 1.1, 0.05)
      << "participant 7's jaw is open";

  // Run 3: participant 7 turns the head 45 degrees: the head pose travels with the frames and turns
  // the avatar (its width on screen shrinks by about cos 45 degrees).
  a_turned = true;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const auto turned_png = testing::WriteTemp("session_turned.png", "");
  output.clear();
  ASSERT_EQ(run_viewer(turned_png, 45, &output, &mutex), 0) << output;
  Result<RgbImage> turned = ReadPng(turned_png);
  ASSERT_TRUE(turned.ok()) << turned.message();
  const Extent turned_extent = RedExtent(*turned, 0, 640);
  EXPECT_NEAR(static_cast<double>(turned_extent.width()) / single.width(),
              std::cos(0.25 * 3.14159265), 0.08);

  publishing = false;
  publisher.join();
  a->Close();
}

std::string Viewer() {
  const char* bin = std::getenv("FACECAST_BIN_DIR");
  return std::string(bin ? bin : ".") + "/facecast-viewer";
}

std::string ReadAll(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// A UDP port that is bound (so nobody else takes it) and never answers: a server that is not there.
struct SilentPort {
  int fd = -1;
  int port = 0;
  SilentPort() {
    fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof addr;
    if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0 &&
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &length) == 0)
      port = ntohs(addr.sin_port);
  }
  ~SilentPort() { ::close(fd); }
};

TEST_F(ViewerSession, AServerThatIsNotThereIsToldApartFromAnEmptySession) {
  const SilentPort silent;
  ASSERT_NE(silent.port, 0) << "could not bind a loopback UDP port";
  const std::string address = "127.0.0.1:" + std::to_string(silent.port);
  const protocol::Key key = protocol::RandomKey();
  const auto token_path = testing::WriteTemp("nobody.token", "");
  ASSERT_TRUE(
      protocol::WriteTokenFile(token_path, Token(key, address, 100, protocol::Role::kSubscribe))
          .ok());
  const auto plane = testing::WriteTemp("nobody_plane.glb", testing::FacePlane::Build().ToGlb());
  const auto png = testing::WriteTemp("nobody.png", "");
  // 4.5 s at 40 fps: past the 3 s handshake timeout.
  const std::string command = Viewer() + " --server " + address + " --token " +
                              token_path.string() + " --avatar " + plane.string() +
                              " --size 320x180 --msaa 0 --fps 40 --frames 180 --screenshot " +
                              png.string() + " 2>&1";
  std::string output;
  FILE* pipe = ::popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::array<char, 256> buffer;
  while (std::fgets(buffer.data(), buffer.size(), pipe)) output.append(buffer.data());
  const int status = ::pclose(pipe);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1) << output;
  EXPECT_NE(output.find("no answer from " + address + " after 3.0 s"), std::string::npos) << output;
  EXPECT_NE(output.find("made with the server's key"), std::string::npos) << output;
}

TEST_F(ViewerSession, SigtermLeavesTheSessionCleanlyAndExitsZero) {
  LocalServer local;
  ASSERT_TRUE(local.Start()) << local.error;
  const protocol::Key& key = local.key;
  const std::string& address = local.address;

  // A publisher watches the roster: the viewer must leave, not time out.
  std::unique_ptr<client::Client> watcher =
      Connect(Token(key, address, 7, protocol::Role::kPublish));
  ASSERT_TRUE(watcher);
  const auto token_path = testing::WriteTemp("sigterm.token", "");
  ASSERT_TRUE(
      protocol::WriteTokenFile(token_path, Token(key, address, 100, protocol::Role::kSubscribe))
          .ok());
  const auto plane = testing::WriteTemp("sigterm_plane.glb", testing::FacePlane::Build().ToGlb());
  const auto log = testing::WriteTemp("sigterm_viewer.log", "");
  const std::string viewer = Viewer();
  const std::string server_flag = address;
  std::vector<std::string> args = {
      viewer,     "--server",     server_flag, "--token", token_path.string(),
      "--avatar", plane.string(), "--size",    "320x180", "--msaa",
      "0",        "--fps",        "30"};
  std::vector<char*> argv;
  argv.reserve(args.size() + 1);
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 2, 1);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, viewer.c_str(), &actions, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&actions);

  bool joined = false, left = false, timed_out = false;
  auto drain = [&] {
    client::Event event;
    while (watcher->PollEvent(&event)) {
      if (event.participant_id != 100) continue;
      if (event.kind == client::Event::kJoined) joined = true;
      if (event.kind == client::Event::kLeft) left = true;
      if (event.kind == client::Event::kTimedOut) timed_out = true;
    }
  };
  EXPECT_TRUE(WaitFor(
      [&] {
        drain();
        return joined;
      },
      15000))
      << ReadAll(log);
  ::kill(pid, SIGTERM);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "the viewer died of a signal\n" << ReadAll(log);
  EXPECT_EQ(WEXITSTATUS(status), 0) << ReadAll(log);
  // The Disconnect reaches the others at once; a timeout would take the token's 5 s.
  EXPECT_TRUE(WaitFor(
      [&] {
        drain();
        return left;
      },
      2000))
      << ReadAll(log);
  EXPECT_FALSE(timed_out);
  EXPECT_NE(ReadAll(log).find("stopping on a signal"), std::string::npos) << ReadAll(log);
  watcher->Close();
}

}  // namespace
}  // namespace facecast::viewer
