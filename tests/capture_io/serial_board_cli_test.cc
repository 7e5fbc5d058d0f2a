// `facecast-capture serial-board` end to end: a real process plays a recording on a
// pseudo-terminal behind a symbolic link, and SerialStrainReader reads it back sample for sample.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "facecast/capture/strain/recording.h"
#include "facecast/capture/strain/serial_board.h"
#include "facecast/capture/strain/serial_reader.h"

extern char** environ;

namespace facecast::capture::strain {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

class SerialBoardCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* bin = std::getenv("FACECAST_BIN_DIR");
    if (bin == nullptr) GTEST_SKIP() << "FACECAST_BIN_DIR not set";
    binary_ = fs::path(bin) / "facecast-capture";
    dir_ = fs::temp_directory_path() / ("facecast_serial_cli_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  pid_t Spawn(const std::vector<std::string>& args) {
    std::vector<std::string> all = {binary_.string(), "serial-board"};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    argv.reserve(all.size() + 1);
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    EXPECT_EQ(posix_spawn(&pid, binary_.c_str(), nullptr, nullptr, argv.data(), environ), 0);
    return pid;
  }
  static int Wait(pid_t pid) {
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  // Volts on the ADC grid, so that the round trip is exact up to the step.
  static Recording MakeRecording(int samples) {
    Recording rec;
    for (int i = 0; i < samples; ++i) {
      rec.time_s.push_back(0.01 * i);
      GaugeVector v;
      for (int g = 0; g < kGaugeCount; ++g) v(g) = 2e-3 * std::sin(0.05 * i + g);
      rec.volts.push_back(v);
    }
    return rec;
  }
  fs::path binary_;
  fs::path dir_;
};

TEST_F(SerialBoardCliTest, PlaysARecordingThatTheReaderReadsBack) {
  const Recording rec = MakeRecording(300);  // 3 s at 100 Hz.
  ASSERT_TRUE(SaveRecording(dir_ / "rec.csv", rec).ok());
  const fs::path link = dir_ / "board";
  const pid_t pid = Spawn({"--recording", (dir_ / "rec.csv").string(), "--link", link.string(),
                           "--header-every", "10"});
  for (int i = 0; i < 200 && !fs::is_symlink(link); ++i) {
    std::this_thread::sleep_for(milliseconds(10));
  }
  ASSERT_TRUE(fs::is_symlink(link));
  SerialReaderOptions options;
  options.path = link.string();
  auto reader = SerialStrainReader::Open(options);
  ASSERT_TRUE(reader.ok()) << reader.message();
  const double half_step = 0.5 * SerialBoardOptions{}.lsb_nv * 1e-9;
  int matched = 0;
  StrainSample sample;
  while ((*reader)->Receive(milliseconds(500), &sample)) {
    const auto row = static_cast<std::size_t>(std::llround(sample.device_time_us / 1e4));
    ASSERT_LT(row, rec.size());
    EXPECT_EQ(sample.sequence, row);
    for (int g = 0; g < kGaugeCount; ++g) {
      ASSERT_NEAR(sample.volts(g), rec.volts[row](g), half_step + 1e-15) << row << " " << g;
    }
    ++matched;
  }
  EXPECT_EQ(Wait(pid), 0);
  // All but what was sent before the reader opened and before its first header.
  EXPECT_GT(matched, 250);
  EXPECT_EQ((*reader)->stats().malformed, 0u);
  EXPECT_FALSE(fs::exists(link));  // Removed at the end.
}

TEST_F(SerialBoardCliTest, StopsCleanlyOnSigtermAndRefusesBadInput) {
  ASSERT_TRUE(SaveRecording(dir_ / "rec.csv", MakeRecording(100)).ok());
  const fs::path link = dir_ / "board";
  const pid_t pid =
      Spawn({"--recording", (dir_ / "rec.csv").string(), "--link", link.string(), "--loop"});
  for (int i = 0; i < 200 && !fs::is_symlink(link); ++i) {
    std::this_thread::sleep_for(milliseconds(10));
  }
  ASSERT_TRUE(fs::is_symlink(link));
  std::this_thread::sleep_for(milliseconds(300));
  ::kill(pid, SIGTERM);
  EXPECT_EQ(Wait(pid), 0);
  EXPECT_FALSE(fs::exists(link));

  EXPECT_EQ(Wait(Spawn({"--help"})), 0);
  EXPECT_NE(Wait(Spawn({"--recording", (dir_ / "missing.csv").string(), "--link", link.string()})),
            0);
  EXPECT_NE(Wait(Spawn({"--recording", (dir_ / "rec.csv").string(), "--link", link.string(),
                        "--speed", "0"})),
            0);
}

}  // namespace
}  // namespace facecast::capture::strain
