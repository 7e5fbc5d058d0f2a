// What the end-to-end tests of `facecast-capture run` (cli_test.cc) and `enrol` (enrol_cli_test.cc)
// share: a scratch folder per test, shell commands run in it, free loopback ports, a real
// facecast-server with its tokens, and the comparison of a coefficients CSV against the simulator's
// truth. Finds the binaries through FACECAST_BIN_DIR (the test is skipped without them).
#pragma once

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <utility>

#include "facecast/shared/channels.h"
#include "facecast/shared/csv.h"

namespace facecast::capture::live::cli_testing {

namespace fs = std::filesystem;

inline std::string Slurp(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A free UDP port on 127.0.0.1 (bound then released: good enough on a test machine); 0 if none.
inline int FreePort() {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return 0;
  }
  socklen_t n = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  close(fd);
  return ntohs(a.sin_port);
}

struct Errors {
  double upper_rmse = 0;  // The eight strain channels.
  double lower_mae = 0;   // The twenty camera channels.
  int rows = 0;
};

// Rows of `estimate` (t, x.<name>) matched to `truth` rows of the same t (device microseconds);
// rows before `skip_s` are left out (the camera's pose lock).
inline Errors Compare(const fs::path& estimate, const fs::path& truth, double skip_s) {
  auto e = CsvTable::Load(estimate);
  auto t = CsvTable::Load(truth);
  EXPECT_TRUE(e.ok()) << e.message();
  EXPECT_TRUE(t.ok()) << t.message();
  Errors out;
  if (!e.ok() || !t.ok()) return out;
  std::map<long long, std::size_t> at;
  for (std::size_t r = 0; r < t->row_count(); ++r) at[std::llround(*t->Number(r, 0) * 1e6)] = r;
  double su = 0, al = 0;
  for (std::size_t r = 0; r < e->row_count(); ++r) {
    const double time = *e->Number(r, 0);
    auto it = at.find(std::llround(time * 1e6));
    if (time < skip_s || it == at.end()) continue;
    for (int c = 0; c < kChannelCount; ++c) {
      const std::string name = "x." + std::string(kChannels[c].name);
      const double d = *e->Number(r, *e->Column(name)) - *t->Number(it->second, *t->Column(name));
      if (c < kFirstLowerChannel) {
        su += d * d;
      } else {
        al += std::abs(d);
      }
    }
    ++out.rows;
  }
  if (out.rows == 0) return out;
  out.upper_rmse = std::sqrt(su / (out.rows * kFirstLowerChannel));
  out.lower_mae = al / (out.rows * kLowerChannelCount);
  return out;
}

// A test in its own folder (temp/<prefix><pid>_<test name>, kept when the test fails), with the
// binaries and, once StartServer ran, a server that TearDown stops.
class LiveCliTest : public ::testing::Test {
 protected:
  explicit LiveCliTest(std::string folder_prefix) : folder_prefix_(std::move(folder_prefix)) {}
  void SetUp() override {
    const char* bin = std::getenv("FACECAST_BIN_DIR");
    if (!bin) GTEST_SKIP() << "FACECAST_BIN_DIR not set";
    bin_ = bin;
    if (!fs::exists(bin_ / "facecast-capture") || !fs::exists(bin_ / "facecast-server"))
      GTEST_SKIP() << "binaries not built";
    dir_ = fs::temp_directory_path() /
           (folder_prefix_ + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (server_pid_ > 0) {
      kill(server_pid_, SIGTERM);
      waitpid(server_pid_, nullptr, 0);
    }
    if (!dir_.empty() && !HasFailure()) fs::remove_all(dir_);
  }
  // `command` run by the shell in the test's folder; its exit code (-1 when it did not exit).
  int Sh(const std::string& command) {
    const std::string full = "cd " + dir_.string() + " && " + command;
    const int status = std::system(full.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string Capture(const std::string& args) const {
    return bin_.string() + "/facecast-capture " + args;
  }
  // Waits up to `seconds` for `file` (in the test's folder) to contain `text`, a tool's line that
  // says it listens ("run: strain from ", "enrol: strain from "), so that the simulated person
  // starts then and not after a fixed sleep that a loaded machine's start-up outlasts. Stops early
  // when `ended` (the tool's thread has returned) is set.
  bool WaitForText(const std::string& file, const std::string& text, double seconds = 60,
                   const std::atomic<bool>* ended = nullptr) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (Slurp(dir_ / file).find(text) == std::string::npos) {
      if (std::chrono::steady_clock::now() > end || (ended && ended->load())) {
        ADD_FAILURE() << file << " never said \"" << text << "\": " << Slurp(dir_ / file);
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return true;
  }
  // A server key, facecast-server on a free port (its log in server.log), and one token per entry
  // of `tokens` for `session` (each entry: "<participant> --role <role> --out <file>").
  void StartServer(const std::string& session, std::initializer_list<const char*> tokens) {
    server_port_ = FreePort();
    ASSERT_EQ(Sh(bin_.string() + "/facecast-server --generate-key server.key >/dev/null 2>&1"), 0);
    server_pid_ = fork();
    if (server_pid_ == 0) {
      const std::string listen = "127.0.0.1:" + std::to_string(server_port_);
      const std::string key = (dir_ / "server.key").string();
      const std::string log = (dir_ / "server.log").string();
      freopen(log.c_str(), "w", stderr);
      execl((bin_ / "facecast-server").c_str(), "facecast-server", "--listen", listen.c_str(),
            "--key", key.c_str(), nullptr);
      _exit(127);
    }
    for (const char* who : tokens) {
      ASSERT_EQ(Sh(bin_.string() + "/facecast-token --key server.key --server 127.0.0.1:" +
                   std::to_string(server_port_) + " --session " + session + " --participant " +
                   who + " >/dev/null 2>&1"),
                0);
    }
  }

  fs::path bin_, dir_;
  pid_t server_pid_ = -1;
  int server_port_ = 0;

 private:
  std::string folder_prefix_;
};

}  // namespace facecast::capture::live::cli_testing
