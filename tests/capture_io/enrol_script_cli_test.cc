// `facecast-capture enrol-script` end to end: the curve file it writes loads as ARKit curves equal
// to EnrolmentPerformance, its prompts follow the schedule, and `simulate --curves` performs it.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "facecast/capture/strain/enrolment.h"
#include "facecast/capture/strain/recording.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::strain {
namespace {

namespace fs = std::filesystem;

// Runs a command line; returns its exit status, its stdout in *out.
int RunCommand(const std::string& command, std::string* out) {
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) out->append(buffer, n);
  const int status = ::pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(EnrolScriptCliTest, WritesTheScriptThatSimulatePerforms) {
  const char* bin = std::getenv("FACECAST_BIN_DIR");
  if (bin == nullptr) GTEST_SKIP() << "FACECAST_BIN_DIR not set";
  const std::string tool = (fs::path(bin) / "facecast-capture").string();
  const fs::path dir =
      fs::temp_directory_path() / ("facecast_enrol_script_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path script = dir / "script.csv";
  std::string out;
  ASSERT_EQ(RunCommand(tool + " enrol-script --out " + script.string() +
                           " --countdown 0.5 --hold 1 --rest 0.5 --ramp 0.2 --prompts 2>/dev/null",
                       &out),
            0);
  // Three prompts per expression: countdown, hold, relax.
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 60);
  EXPECT_NE(out.find("    8.50  [ 5/20] HOLD right brow up  1.0 s"), std::string::npos) << out;

  auto curves = LoadArkitCurves(script);
  ASSERT_TRUE(curves.ok()) << curves.message();
  EnrolmentTiming timing;
  timing.countdown_s = 0.5;
  timing.hold_s = 1;
  timing.rest_s = 0.5;
  const auto schedule = EnrolmentSchedule(timing);
  const Performance truth = EnrolmentPerformance(schedule, 100, 0.2);
  ASSERT_EQ(curves->time_s.size(), truth.time_s.size());
  for (std::size_t i = 0; i < truth.time_s.size(); i += 7) {
    EXPECT_NEAR(curves->time_s[i], truth.time_s[i], 1e-6);
    for (int c = 0; c < kChannelCount; ++c) {
      ASSERT_NEAR(curves->weights[i][static_cast<std::size_t>(c)], truth.face[i](c), 1e-6) << i;
    }
  }

  std::string ignored;
  ASSERT_EQ(RunCommand(tool + " simulate --out " + (dir / "sim").string() + " --curves " +
                           script.string() + " >/dev/null 2>&1",
                       &ignored),
            0);
  auto performed = LoadRecording(dir / "sim" / "performance.csv");
  ASSERT_TRUE(performed.ok()) << performed.message();
  EXPECT_NEAR(performed->time_s.back(), 40.0, 0.05);  // 20 x (0.5 + 1 + 0.5) s.
  ASSERT_TRUE(performed->has_face());
  // The simulated person holds "smile" (step 8) in the middle of its hold.
  const auto smile_row = static_cast<std::size_t>(std::lround((7 * 2.0 + 0.5 + 0.5) * 100));
  EXPECT_NEAR(performed->face[smile_row](*ChannelIndex("mouthSmileLeft")), 1.0, 1e-3);

  EXPECT_NE(
      RunCommand(tool + " enrol-script --out " + script.string() + " --hold 0 2>/dev/null", &out),
      0);
  EXPECT_NE(
      RunCommand(tool + " enrol-script --out " + script.string() + " --ramp 5 2>/dev/null", &out),
      0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace facecast::capture::strain
