// The enrol command-line tests' fixture (enrol_cli_test.cc, enrol_rig_cli_test.cc): enrol and the
// simulated person (`simulate --live --enrolment`) as real processes on loopback.
#pragma once

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>

#include "live_cli_fixture.h"

namespace facecast::capture::live::enrol_testing {

using cli_testing::FreePort;
using cli_testing::Slurp;

// The shortened enrolment both sides use: 20 x (0.2 + 0.5 + 0.3) s of expressions, then a 6 s
// calibration sequence.
constexpr const char* kTiming = " --countdown 0.2 --hold 0.5 --rest 0.3 --sequence-seconds 6";

class EnrolCli : public cli_testing::LiveCliTest {
 protected:
  EnrolCli() : LiveCliTest("facecast_enrol_cli_") {}
  // enrol and the simulated person together; returns enrol's exit code. `person` is the
  // simulator's flags after --strain/--camera/--pose ("" = no simulator at all).
  int Enrol(const std::string& enrol_flags, const std::string& person) {
    const int strain = FreePort(), camera = FreePort(), pose = FreePort();
    const std::string ports = " --strain udp://127.0.0.1:" + std::to_string(strain);
    int code = -1;
    std::atomic<bool> ended{false};
    std::thread enrol([&] {
      code =
          Sh(Capture("enrol" + ports + " --rgbd synthetic:7@127.0.0.1:" + std::to_string(camera) +
                     " --pose udp://127.0.0.1:" + std::to_string(pose) + " " + enrol_flags +
                     " >enrol.out 2>enrol.err"));
      ended = true;
    });
    // The camera's person is made, the threads listen.
    if (!person.empty() && WaitForText("enrol.err", "enrol: strain from ", 60, &ended)) {
      EXPECT_EQ(
          Sh(Capture("simulate --live" + ports + " --camera 127.0.0.1:" + std::to_string(camera) +
                     " --pose udp://127.0.0.1:" + std::to_string(pose) + " " + person +
                     " >sim.out 2>sim.err")),
          0)
          << Slurp(dir_ / "sim.err");
    }
    enrol.join();
    return code;
  }
  // enrol with a simulated person whose strain (and, with_camera, camera scene) fail it part way;
  // enrol must exit 1. Returns enrol's stderr.
  std::string FailedEnrol(bool with_camera, const std::string& person) {
    const int strain = FreePort(), camera = FreePort();
    std::atomic<bool> ended{false};
    std::thread enrol([&] {
      EXPECT_EQ(Sh(Capture("enrol --strain udp://127.0.0.1:" + std::to_string(strain) +
                           " --rgbd synthetic:7@127.0.0.1:" + std::to_string(camera) +
                           " --out me --quiet" + kTiming + " >enrol.out 2>enrol.err")),
                1);
      ended = true;
    });
    WaitForText("enrol.err", "enrol: strain from ", 60, &ended);
    const std::string camera_flag =
        with_camera ? " --camera 127.0.0.1:" + std::to_string(camera) : std::string();
    EXPECT_EQ(Sh(Capture("simulate --live --strain udp://127.0.0.1:" + std::to_string(strain) +
                         camera_flag + " " + person + " >sim.out 2>sim.err")),
              0);
    enrol.join();
    return Slurp(dir_ / "enrol.err");
  }
};

}  // namespace facecast::capture::live::enrol_testing
