// The server's log names sessions by the name sealed in the token (layout 2), end to end: a real
// facecast-server process, tokens from the real facecast-token, clients over real UDP sockets. A
// name with hostile bytes (minted past facecast-token, as anyone holding the key could) shows up
// escaped and cannot forge a log line; a layout-1 token (384 bytes, no name) still joins, named by
// its id.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cinttypes>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "net_test_util.h"

namespace facecast::testing {
namespace {

namespace fs = std::filesystem;
using test_support::Bin;
using test_support::FreePort;
using test_support::Shell;

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// How the log names a session: "'NAME' (16 hex digits of its id)".
std::string Label(const std::string& escaped_name, const std::string& name) {
  char id[17];
  std::snprintf(id, sizeof id, "%016" PRIx64, protocol::SessionIdFromName(name));
  return escaped_name.empty() ? std::string(id) : "'" + escaped_name + "' (" + id + ")";
}

class SessionNameLog : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(protocol::InitCrypto());
    dir_ = fs::temp_directory_path() / ("facecast_name_log_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    key_path_ = (dir_ / "server.key").string();
    key_ = protocol::RandomKey();
    ASSERT_TRUE(protocol::WriteKeyFile(key_path_, key_).ok());
    address_ = "127.0.0.1:" + std::to_string(FreePort(SOCK_DGRAM));
    log_ = dir_ / "server.log";
    pid_ = ::fork();
    ASSERT_GE(pid_, 0);
    if (pid_ == 0) {
      const int fd = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 2);
      const std::string server = Bin("facecast-server");
      ::execl(server.c_str(), server.c_str(), "--listen", address_.c_str(), "--key",
              key_path_.c_str(), static_cast<char*>(nullptr));
      std::_Exit(127);
    }
    ASSERT_TRUE(LogShows("serving on UDP")) << ReadText(log_);
  }
  void TearDown() override {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
    std::printf("--- server log\n%s---\n", ReadText(log_).c_str());
    fs::remove_all(dir_);
  }
  bool LogShows(const std::string& text, int timeout_ms = 10000) {
    return WaitFor([&] { return ReadText(log_).find(text) != std::string::npos; }, timeout_ms);
  }
  static bool Connected(client::Client& c) {
    return WaitFor([&] { return c.state() == client::State::kConnected; }, 10000);
  }

  fs::path dir_, log_;
  std::string key_path_, address_;
  protocol::Key key_{};
  pid_t pid_ = -1;
};

TEST_F(SessionNameLog, JoinReplaceTimeoutAndLeaveNameTheSession) {
  const std::string token = (dir_ / "p1.token").string();
  std::string out;
  ASSERT_EQ(Shell(Bin("facecast-token") + " --key " + key_path_ + " --server " + address_ +
                      " --session standup --participant 1 --role publish --out " + token,
                  &out),
            0)
      << out;
  EXPECT_EQ(fs::file_size(token), protocol::kConnectTokenBytes);
  Result<protocol::ConnectToken> t1 = protocol::ReadTokenFile(token);
  ASSERT_TRUE(t1.ok()) << t1.message();
  const std::string standup = Label("standup", "standup");

  auto first = Connect(*t1);
  ASSERT_TRUE(first && Connected(*first));
  EXPECT_TRUE(LogShows("participant 1 joined session " + standup + " as publish (slot 0"))
      << ReadText(log_);

  // The same token from a second client replaces the first, in place.
  auto second = Connect(*t1);
  ASSERT_TRUE(second && Connected(*second));
  EXPECT_TRUE(LogShows("participant 1 of session " + standup + " replaced by a new connection"))
      << ReadText(log_);

  // A member that falls silent (its datagrams stop at a proxy) times out after its token's 1 s.
  LossyProxy proxy(static_cast<std::uint16_t>(std::stoi(address_.substr(10))), 0, 0, 0, 15);
  auto quiet = Connect(MakeToken(key_, address_, "standup", 2, protocol::Role::kSubscribe, 1),
                       proxy.address());
  ASSERT_TRUE(quiet && Connected(*quiet));
  EXPECT_TRUE(LogShows("participant 2 joined session " + standup + " as subscribe"));
  proxy.set_loss(1.0);
  EXPECT_TRUE(LogShows("participant 2 timed out (session " + standup + ", 1 left)"))
      << ReadText(log_);
  quiet.reset();

  second->Close();
  EXPECT_TRUE(LogShows("participant 1 left (session " + standup + ", 0 left)")) << ReadText(log_);
  first.reset();
}

TEST_F(SessionNameLog, HostileNamesAreEscapedAndLayoutOneTokensStillJoin) {
  // Bytes facecast-token refuses, sealed by hand with the server's key: a newline and a forged
  // line after it, a terminal escape, a quote and a bidirectional override.
  const std::string hostile = "x\n[info] participant 9 joined session 'ceo'\x1b[31m'\xe2\x80\xae";
  ASSERT_LE(hostile.size(), protocol::kMaxSessionNameBytes);
  ASSERT_NE(protocol::SessionNameError(hostile), "");
  protocol::ConnectToken t = MakeToken(key_, address_, "placeholder", 3);
  protocol::PrivateToken p;
  p.session_id = protocol::SessionIdFromName(hostile);
  p.participant_id = 3;
  p.client_to_server_key = t.client_to_server_key;
  p.server_to_client_key = t.server_to_client_key;
  p.session_name = protocol::SessionName::From(hostile);
  t.sealed = protocol::SealPrivateToken(p, t.expire_unix_s, t.nonce, key_);
  auto evil = Connect(t);
  ASSERT_TRUE(evil && Connected(*evil));
  const std::string escaped =
      "x\\x0a[info] participant 9 joined session \\x27ceo\\x27\\x1b[31m\\x27\\xe2\\x80\\xae";
  EXPECT_TRUE(LogShows("participant 3 joined session " + Label(escaped, hostile) + " as publish"))
      << ReadText(log_);
  const std::string log = ReadText(log_);
  EXPECT_EQ(log.find("\n[info] participant 9"), std::string::npos) << log;
  EXPECT_EQ(log.find('\x1b'), std::string::npos) << log;
  EXPECT_EQ(log.find("\xe2\x80\xae"), std::string::npos) << log;

  // A layout-1 token, as made before the name was sealed in: it joins, and the log has its id.
  protocol::TokenRequest r;
  r.server_address = address_;
  r.session_name = "legacy";
  r.participant_id = 4;
  r.layout = protocol::TokenLayout::kV1;
  Result<protocol::ConnectToken> old = protocol::IssueToken(r, key_, protocol::UnixNowSeconds());
  ASSERT_TRUE(old.ok()) << old.message();
  ASSERT_EQ(protocol::SerializeToken(*old).size(), protocol::kConnectTokenBytesV1);
  const fs::path old_path = dir_ / "legacy.token";
  ASSERT_TRUE(protocol::WriteTokenFile(old_path, *old).ok());
  Result<protocol::ConnectToken> read_back = protocol::ReadTokenFile(old_path);
  ASSERT_TRUE(read_back.ok()) << read_back.message();
  auto legacy = Connect(*read_back);
  ASSERT_TRUE(legacy && Connected(*legacy));
  EXPECT_TRUE(LogShows("participant 4 joined session " + Label("", "legacy") + " as publish"))
      << ReadText(log_);
  // A layout-2 member of the same session gives it its name.
  auto named = Connect(MakeToken(key_, address_, "legacy", 5, protocol::Role::kSubscribe));
  ASSERT_TRUE(named && Connected(*named));
  EXPECT_TRUE(LogShows("participant 5 joined session " + Label("legacy", "legacy")))
      << ReadText(log_);
}

// facecast-token refuses a bad name before writing anything, naming the field and the byte.
TEST_F(SessionNameLog, FacecastTokenRefusesBadNames) {
  const std::string base = Bin("facecast-token") + " --key " + key_path_ + " --server " + address_ +
                           " --participant 1 --role publish --out " +
                           (dir_ / "bad.token").string() + " --session ";
  std::string out;
  EXPECT_EQ(Shell(base + "\"$(printf 'a\\nb')\"", &out), 2);
  EXPECT_NE(out.find("--session: byte 2 of the name is the control character U+000A"),
            std::string::npos)
      << out;
  EXPECT_EQ(Shell(base + "\"$(printf 'ab\\377')\"", &out), 2);
  EXPECT_NE(out.find("--session: byte 3 of the name is not valid UTF-8"), std::string::npos) << out;
  EXPECT_EQ(Shell(base + std::string(64, 'n'), &out), 2);
  EXPECT_NE(out.find("--session: expected a name of 1 to 63 bytes, got 64"), std::string::npos)
      << out;
  EXPECT_FALSE(fs::exists(dir_ / "bad.token"));
  EXPECT_EQ(Shell(base + "'caf\xc3\xa9 \xe6\x97\xa5'", &out), 0) << out;
}

}  // namespace
}  // namespace facecast::testing
