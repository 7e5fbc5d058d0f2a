// `facecast-capture enrol` end to end on the simulated headset, as a user runs it: real processes,
// real UDP on loopback. The simulated person (subject 0, training wearing) performs the enrolment
// (`simulate --live --enrolment`, a shortened timing so that the test stays well under a minute)
// in front of the camera outside the headset; enrol writes ME.model, FACE.model and the report.
// Then (a second test, with this one's models: a ctest fixture) those models go live: `run` against
// a real server on a new wearing (calibrated offline) and its published coefficients are compared
// with the simulator's truth, and with the same model's offline figure (`map` of the wearing with
// the simulator's b). Bad input: no camera frames, a strain source that stops, a person who does
// not move, no strain at all.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>

#include "enrol_cli_fixture.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/capture/strain/model.h"
#include "facecast/shared/csv.h"

namespace facecast::capture::live {
namespace {

namespace fs = std::filesystem;

using cli_testing::Compare;
using cli_testing::Errors;
using cli_testing::FreePort;
using cli_testing::Slurp;
using enrol_testing::EnrolCli;
using enrol_testing::kTiming;

// Where EnrolsThePersonFromTheOutsideCamera leaves its models for EnrolledModelsGoLive... (a ctest
// fixture, tests/capture_live/CMakeLists.txt): the two were one test of 50-60 s.
fs::path Enrolled() { return FACECAST_TEST_ENROLLED_DIR; }

TEST_F(EnrolCli, EnrolsThePersonFromTheOutsideCamera) {
  fs::remove_all(Enrolled());  // A failed enrolment leaves none for the live test.
  ASSERT_EQ(Enrol(std::string("--out me --quiet --rig-iterations 1") + kTiming,
                  std::string("--enrolment --truth enrol_truth.csv --ramp 0.25") + kTiming),
            0)
      << Slurp(dir_ / "enrol.err");
  for (const char* file :
       {"me/ME.model", "me/FACE.model", "me/report.txt", "me/enrolment.csv", "me/sequence.csv",
        "me/pose.csv", "me/fit_browInnerUp.png", "me/fit_rmse.png", "me/cv_error.png"})
    EXPECT_TRUE(fs::exists(dir_ / file)) << file;
  auto model = strain::LoadUserModel(dir_ / "me/ME.model");
  ASSERT_TRUE(model.ok()) << model.message();
  auto face = face::LoadPersonalFace(dir_ / "me/FACE.model");
  ASSERT_TRUE(face.ok()) << face.message();
  const std::string report = Slurp(dir_ / "me/report.txt");
  EXPECT_NE(report.find("by cross-validation"), std::string::npos) << report;
  // FACE.model is rigged from the holds by default.
  EXPECT_NE(report.find("rigged; per alternation (mm):"), std::string::npos) << report;
  EXPECT_TRUE(fs::exists(dir_ / "me/rig_residual.png"));
  // The prompts reached the terminal, in order.
  const std::string err = Slurp(dir_ / "enrol.err");
  const std::size_t smile = err.find("HOLD smile"), lips_in = err.find("HOLD lips in"),
                    sequence = err.find("calibration sequence: pose 11/11");
  EXPECT_NE(smile, std::string::npos) << err;
  EXPECT_LT(smile, lips_in);
  EXPECT_LT(lips_in, sequence);
  // The reference the model was trained on: the full-face tracker's upper face against the
  // simulator's truth (the first second, the personalisation's neutral, left out). Upper RMSE
  // 0.060-0.063 in three runs at load 10-14 with each camera frame timed at its stamp; main's build
  // before that, paired with them: 0.076-0.107 (frames late by their rendering, more so with load;
  // 0.144 was seen at 13 fps). The bound is the old one, for a machine slower still. Since the
  // simulated head moves in front of the camera (SeatedHeadMotion, capture/live/README.md "The
  // simulated head moves in enrol too"): 0.084-0.102 / 0.039-0.043 with the outside tracker's
  // one-frame pose memory (0.255-0.258 / 0.116-0.117 with the headset's 100 frames: over the
  // bound; with the head still 0.056-0.058 / 0.026-0.029).
  const Errors reference = Compare(dir_ / "me/enrolment.csv", dir_ / "enrol_truth.csv", 1.0);
  std::printf("enrolment reference (full-face tracking): upper RMSE %.4f, lower MAE %.4f over %d\n",
              reference.upper_rmse, reference.lower_mae, reference.rows);
  EXPECT_GT(reference.rows, 1000);
  EXPECT_LT(reference.upper_rmse, 0.2);
  EXPECT_LT(reference.lower_mae, 0.12);
  if (HasFailure()) return;
  // The models for the live test, the marker last.
  fs::create_directories(Enrolled());
  for (const char* file : {"ME.model", "FACE.model"})
    fs::copy_file(dir_ / "me" / file, Enrolled() / file, fs::copy_options::overwrite_existing);
  std::ofstream(Enrolled() / "complete") << "EnrolCli.EnrolsThePersonFromTheOutsideCamera\n";
}

// The enrolled models in `run` on a new wearing, against the truth and the same session offline.
TEST_F(EnrolCli, EnrolledModelsGoLiveAndMatchTheTruth) {
  ASSERT_TRUE(fs::exists(Enrolled() / "complete"))
      << "no enrolment in " << Enrolled()
      << ": EnrolCli.EnrolsThePersonFromTheOutsideCamera makes it (ctest runs it first: it is "
         "this test's fixture, capture_live_enrolled)";
  fs::create_directories(dir_ / "me");
  for (const char* file : {"ME.model", "FACE.model"})
    fs::copy_file(Enrolled() / file, dir_ / "me" / file);
  auto model = strain::LoadUserModel(dir_ / "me/ME.model");
  ASSERT_TRUE(model.ok()) << model.message();

  // A new wearing, calibrated offline.
  ASSERT_EQ(Sh(Capture("simulate --out w1 --subject 0 --wearing 1 --duration 5 >/dev/null 2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("calibrate --model me/ME.model --recording w1/sequence.csv --out w1.calib "
                       ">/dev/null 2>&1")),
            0);
  // Live: the enrolled models in `run` on the simulated headset.
  StartServer("enrol", {"1 --role publish --out p1.token"});
  if (HasFatalFailure()) return;
  const int strain_port = FreePort(), camera_port = FreePort();
  const std::string run = Capture(
      "run --model me/ME.model --face me/FACE.model --token p1.token --calibration w1.calib "
      "--quiet --strain udp://127.0.0.1:" +
      std::to_string(strain_port) + " --rgbd synthetic:7@127.0.0.1:" + std::to_string(camera_port) +
      " --record rec --seconds 9 >run.out 2>run.err");
  std::thread live([&] { EXPECT_EQ(Sh(run), 0) << Slurp(dir_ / "run.err"); });
  WaitForText("run.err", "run: strain from ");  // The synthetic camera's person is made.
  EXPECT_EQ(Sh(Capture("simulate --live --strain udp://127.0.0.1:" + std::to_string(strain_port) +
                       " --camera 127.0.0.1:" + std::to_string(camera_port) +
                       " --truth truth.csv --subject 0 --wearing 1 --duration 6 >sim.out "
                       "2>sim.err")),
            0);
  live.join();
  // The same session offline: every recorded camera frame tracked, the recorded strain mapped with
  // that lower face.
  ASSERT_EQ(Sh(Capture("track --face me/FACE.model --sequence rec/rgbd --out rec_b.csv >/dev/null "
                       "2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("map --model me/ME.model --calibration w1.calib --recording rec/strain.csv "
                       "--lower-face rec_b.csv --out offline.csv >/dev/null 2>&1")),
            0);
  const Errors live_err = Compare(dir_ / "rec/coefficients.csv", dir_ / "truth.csv", 1.0);
  const Errors offline = Compare(dir_ / "offline.csv", dir_ / "truth.csv", 1.0);
  std::printf(
      "enrolled models live: upper RMSE %.4f, lower MAE %.4f over %d frames; the same session "
      "offline: upper %.4f, lower %.4f\n",
      live_err.upper_rmse, live_err.lower_mae, live_err.rows, offline.upper_rmse,
      offline.lower_mae);
  EXPECT_GT(live_err.rows, 180);  // ~5 s at 60 Hz.
  EXPECT_LT(live_err.upper_rmse, 1.5 * offline.upper_rmse + 0.02) << Slurp(dir_ / "run.err");
  EXPECT_LT(live_err.lower_mae, 1.5 * offline.lower_mae + 0.02) << Slurp(dir_ / "run.err");
  // Within the figures of the model trained offline on 60 s of free performance
  // (capture_live_cli_test: live 0.177-0.194 upper RMSE, 0.087-0.094 lower MAE), with margin for
  // the shortened enrolment and this machine's load.
  EXPECT_LT(live_err.upper_rmse, 0.25);
  EXPECT_LT(live_err.lower_mae, 0.15);
}

// Strain arrives but no camera frame does (the simulator sends no scene): enrol stops at the end
// of the neutral pose and says why.
TEST_F(EnrolCli, NoCameraFramesSays) {
  const std::string err = FailedEnrol(false, "--duration 3");
  EXPECT_NE(err.find("camera: only 0 camera frames arrived during the neutral pose"),
            std::string::npos)
      << err;
  EXPECT_FALSE(fs::exists(dir_ / "me")) << "a failed enrolment leaves nothing behind";
}

// The strain stream stops after 3 s of the 26 s enrolment.
TEST_F(EnrolCli, AStrainSourceThatStopsSays) {
  const std::string err =
      FailedEnrol(true, std::string("--enrolment --duration 3 --ramp 0.25") + kTiming);
  EXPECT_NE(err.find("the strain stream stopped at 3."), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_ / "me")) << "a failed enrolment leaves nothing behind";
}

// The rigging's flags (and --still-head with a real camera) are checked before anything is opened,
// and so are personalize's offline ones.
TEST_F(EnrolCli, BadRiggingFlagsSay) {
  EXPECT_EQ(Sh(Capture("enrol --strain udp://127.0.0.1:1 --rgbd synthetic --out me "
                       "--rig-smoothness 0 >enrol.out 2>enrol.err")),
            1);
  EXPECT_NE(Slurp(dir_ / "enrol.err").find("--rig-smoothness must be positive"), std::string::npos)
      << Slurp(dir_ / "enrol.err");
  EXPECT_EQ(Sh(Capture("enrol --strain udp://127.0.0.1:1 --rgbd synthetic --out me "
                       "--rig-iterations 99 >enrol.out 2>enrol.err")),
            1);
  EXPECT_NE(Slurp(dir_ / "enrol.err").find("--rig-iterations must be in [0, 50]"),
            std::string::npos)
      << Slurp(dir_ / "enrol.err");
  EXPECT_EQ(Sh(Capture("enrol --strain udp://127.0.0.1:1 --rgbd sequence:rec/rgbd --out me "
                       "--still-head >enrol.out 2>enrol.err")),
            1);
  EXPECT_NE(Slurp(dir_ / "enrol.err").find("--still-head is for --rgbd synthetic"),
            std::string::npos)
      << Slurp(dir_ / "enrol.err");
  EXPECT_EQ(Sh(Capture("personalize --sequence nowhere --out f.model --outside-camera-cm 5 "
                       ">p.out 2>p.err")),
            1);
  EXPECT_NE(Slurp(dir_ / "p.err").find("--outside-camera-cm: expected 20 to 150"),
            std::string::npos)
      << Slurp(dir_ / "p.err");
  EXPECT_FALSE(fs::exists(dir_ / "me"));
}

TEST_F(EnrolCli, NoStrainSays) {
  EXPECT_EQ(Enrol("--out me --wait-seconds 1", ""), 1);
  const std::string err = Slurp(dir_ / "enrol.err");
  EXPECT_NE(err.find("no strain sample arrived"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_ / "me")) << "a failed enrolment leaves nothing behind";
}

}  // namespace
}  // namespace facecast::capture::live
