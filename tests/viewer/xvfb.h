// Starts a private Xvfb for GL tests on a free display number and points DISPLAY at it, so tests
// never draw on a developer's screen and CI needs no X server. Mesa's llvmpipe renders in software.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

extern char** environ;

namespace facecast::viewer::testing {

class Xvfb {
 public:
  // nullptr when Xvfb is missing or does not come up (tests then fail with that reason).
  static std::unique_ptr<Xvfb> Start(std::string* why) {
    for (int attempt = 0; attempt < 40; ++attempt) {
      const int display = 100 + static_cast<int>((::getpid() + attempt * 7) % 400);
      const std::string number = std::to_string(display);
      std::string socket = "/tmp/.X11-unix/X";
      socket += number;
      std::string lock = "/tmp/.X";
      lock.append(number).append("-lock");
      if (std::filesystem::exists(socket) || std::filesystem::exists(lock)) {
        continue;
      }
      std::string name = ":";
      name += number;
      const char* argv[] = {"Xvfb",      name.c_str(), "-screen",  "0",    "1920x1200x24",
                            "-nolisten", "tcp",        "-noreset", nullptr};
      pid_t pid = 0;
      posix_spawn_file_actions_t actions;
      posix_spawn_file_actions_init(&actions);
      posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
      posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
      const int rc =
          posix_spawnp(&pid, "Xvfb", &actions, nullptr, const_cast<char**>(argv), environ);
      posix_spawn_file_actions_destroy(&actions);
      if (rc != 0) {
        *why = "cannot start Xvfb (is the xvfb package installed?)";
        return nullptr;
      }
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
      while (std::chrono::steady_clock::now() < deadline) {
        int status = 0;
        if (::waitpid(pid, &status, WNOHANG) == pid)
          break;  // Lost a race for the number: next one.
        if (std::filesystem::exists(socket)) {
          // The socket may be another Xvfb's that won the race for this number: ours then exits
          // ("server already active"); only a child still running is ours.
          std::this_thread::sleep_for(std::chrono::milliseconds(200));
          if (::waitpid(pid, &status, WNOHANG) == pid) break;
          ::setenv("DISPLAY", name.c_str(), 1);
          return std::unique_ptr<Xvfb>(new Xvfb(pid, name));
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      ::kill(pid, SIGTERM);
      ::waitpid(pid, nullptr, 0);
    }
    *why = "Xvfb did not come up on any display number tried";
    return nullptr;
  }
  ~Xvfb() {
    ::kill(pid_, SIGTERM);
    ::waitpid(pid_, nullptr, 0);
  }
  const std::string& display() const { return display_; }

 private:
  Xvfb(pid_t pid, std::string display) : pid_(pid), display_(std::move(display)) {}
  pid_t pid_;
  std::string display_;
};

}  // namespace facecast::viewer::testing
