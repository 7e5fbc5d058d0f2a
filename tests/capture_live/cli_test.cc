// `facecast-capture run` end to end on the simulated headset, as a user runs it: real processes,
// a real server, real UDP on loopback. A live session's published coefficients (run --record)
// against the simulator's truth, and against the same performance processed offline (render ->
// track -> map). Finds the binaries through FACECAST_BIN_DIR.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "facecast/bridge/mappings.h"
#include "facecast/capture/strain/acquisition.h"
#include "facecast/capture/strain/model.h"
#include "facecast/capture/strain/pipeline.h"
#include "facecast/client/client.h"
#include "facecast/protocol/token.h"
#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/csv.h"
#include "live_cli_fixture.h"

namespace facecast::capture::live {
namespace {

namespace fs = std::filesystem;

using cli_testing::Compare;
using cli_testing::Errors;
using cli_testing::FreePort;
using cli_testing::Slurp;

class RunCli : public cli_testing::LiveCliTest {
 protected:
  RunCli() : LiveCliTest("facecast_live_cli_") {}
  // A subscribe-only member of the session in this process (viewer.token, made by Prepare).
  Result<std::unique_ptr<client::Client>> JoinAsViewer() const {
    auto token = protocol::ReadTokenFile(dir_ / "viewer.token");
    if (!token.ok()) return token.status();
    client::EngineOptions options;
    options.token = *token;
    return client::Client::Create(options);
  }
  std::string Capture(const std::string& args) {
    return bin_.string() + "/facecast-capture " + args;
  }
  // Until the viewer has a frame of participant 1 (up to 60 s).
  static bool WaitForFirstFrame(client::Client& viewer) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    Frame f;
    while (!viewer.Sample(1, client::Client::NowUs(), &f)) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return true;
  }
  // The person: a strain model trained at wearing 0, a calibration of wearing 1 (offline), a
  // personalised face of avatar 7; a server and tokens.
  void Prepare() {
    ASSERT_EQ(
        Sh(Capture("simulate --out w0 --subject 0 --wearing 0 --duration 60 >/dev/null 2>&1")), 0);
    ASSERT_EQ(Sh(Capture("train --recording w0/performance.csv --reference w0/sequence.csv --out "
                         "user.model >/dev/null 2>&1")),
              0);
    ASSERT_EQ(
        Sh(Capture("simulate --out w1 --subject 0 --wearing 1 --duration 30 >/dev/null 2>&1")), 0);
    ASSERT_EQ(Sh(Capture("calibrate --model user.model --recording w1/sequence.csv --out w1.calib "
                         ">/dev/null 2>&1")),
              0);
    ASSERT_EQ(Sh(Capture("render --out neutral --seed 7 --neutral --frames 10 >/dev/null 2>&1")),
              0);
    ASSERT_EQ(Sh(Capture("personalize --sequence neutral --out face.model >/dev/null 2>&1")), 0);
    StartServer("live",
                {"1 --role publish --out p1.token", "100 --role subscribe --out viewer.token"});
  }
};

TEST_F(RunCli, LiveSessionMatchesTheTruthAsWellAsOfflineProcessing) {
  Prepare();
  if (HasFatalFailure()) return;
  const int strain_port = FreePort(), camera_port = FreePort();
  // A viewer in this process: what the session sees of participant 1.
  auto viewer = JoinAsViewer();
  ASSERT_TRUE(viewer.ok()) << viewer.message();

  const std::string run = Capture(
      "run --model user.model --face face.model --token p1.token --calibration w1.calib "
      "--strain udp://127.0.0.1:" +
      std::to_string(strain_port) + " --rgbd synthetic:7@127.0.0.1:" + std::to_string(camera_port) +
      " --record rec --seconds 12 >run.out 2>run.err");
  std::thread live([&] { EXPECT_EQ(Sh(run), 0) << Slurp(dir_ / "run.err"); });
  WaitForText("run.err", "run: strain from ");  // The synthetic camera's person is made.
  std::thread person([&] {
    EXPECT_EQ(Sh(Capture("simulate --live --strain udp://127.0.0.1:" + std::to_string(strain_port) +
                         " --camera 127.0.0.1:" + std::to_string(camera_port) +
                         " --truth truth.csv --subject 0 --wearing 1 --duration 8 >sim.out "
                         "2>sim.err")),
              0);
  });
  // The looks start with participant 1's first frame: the simulator's start-up (seconds beside a
  // CPU hog) is not part of the session.
  EXPECT_TRUE(WaitForFirstFrame(**viewer));
  int seen = 0, simulated = 0, pose_lost = 0;
  for (int i = 0; i < 100; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    Frame f;
    if ((*viewer)->Sample(1, client::Client::NowUs(), &f)) {
      ++seen;
      simulated += (f.flags & kSimulated) ? 1 : 0;
      pose_lost += (f.flags & kHeadPoseLost) ? 1 : 0;
    }
  }
  person.join();
  live.join();
  (*viewer)->Close();
  EXPECT_GT(seen, 50) << "the viewer saw participant 1 in only " << seen << " of 100 looks";
  EXPECT_EQ(simulated, seen);
  EXPECT_EQ(pose_lost, seen);  // No --pose.
  const std::string out = Slurp(dir_ / "run.out");
  EXPECT_NE(out.find("published "), std::string::npos) << out;
  EXPECT_NE(Slurp(dir_ / "run.err").find("run: strain 10"), std::string::npos);  // ~100 Hz lines.

  // The same performance offline: render what the simulator showed, track it, map the recorded
  // strain with that lower face.
  ASSERT_EQ(
      Sh(Capture("render --out offline --seed 7 --curves truth.csv --fps 30 >/dev/null 2>&1")), 0);
  ASSERT_EQ(
      Sh(Capture("track --face face.model --sequence offline --out offline_b.csv >/dev/null 2>&1")),
      0);
  ASSERT_EQ(Sh(Capture("map --model user.model --calibration w1.calib --recording rec/strain.csv "
                       "--lower-face offline_b.csv --out offline.csv >/dev/null 2>&1")),
            0);
  // The recording replays: the live strain with the live b maps to exactly what was published.
  ASSERT_EQ(Sh(Capture("map --model user.model --calibration w1.calib --recording rec/strain.csv "
                       "--out replay.csv >/dev/null 2>&1")),
            0);
  const Errors live_err = Compare(dir_ / "rec/coefficients.csv", dir_ / "truth.csv", 1.0);
  const Errors offline_err = Compare(dir_ / "offline.csv", dir_ / "truth.csv", 1.0);
  const Errors replay_vs_live = Compare(dir_ / "replay.csv", dir_ / "rec/coefficients.csv", 0.0);
  std::printf("live: upper RMSE %.4f, lower MAE %.4f over %d frames; offline: %.4f, %.4f over %d\n",
              live_err.upper_rmse, live_err.lower_mae, live_err.rows, offline_err.upper_rmse,
              offline_err.lower_mae, offline_err.rows);
  EXPECT_GT(live_err.rows, 250);  // ~7 s at 60 Hz.
  EXPECT_LT(replay_vs_live.upper_rmse, 1e-6);
  EXPECT_LT(replay_vs_live.lower_mae, 1e-6);
  // Live near the offline error: it maps with the latest camera frame (up to a frame period old)
  // and tracks only the frames its camera thread gets to on this loaded machine (run.out counts
  // them; 20-30 of 30 per second here, fewer under heavy load), while offline tracks every frame.
  EXPECT_LT(live_err.upper_rmse, 1.5 * offline_err.upper_rmse + 0.02) << out;
  EXPECT_LT(live_err.lower_mae, 1.5 * offline_err.lower_mae + 0.02) << out;
  EXPECT_LT(live_err.upper_rmse, 0.3);
  EXPECT_LT(live_err.lower_mae, 0.15);
  // The whole session re-evaluated offline from its recording: track the recorded RGB-D sequence,
  // map the recorded strain with that lower face.
  ASSERT_EQ(
      Sh(Capture("track --face face.model --sequence rec/rgbd --out rec_b.csv >/dev/null 2>&1")),
      0);
  ASSERT_EQ(Sh(Capture("map --model user.model --calibration w1.calib --recording rec/strain.csv "
                       "--lower-face rec_b.csv --out reevaluated.csv >/dev/null 2>&1")),
            0);
  const Errors reevaluated = Compare(dir_ / "reevaluated.csv", dir_ / "truth.csv", 1.0);
  std::printf("re-evaluated from the recording: upper RMSE %.4f, lower MAE %.4f\n",
              reevaluated.upper_rmse, reevaluated.lower_mae);
  EXPECT_LT(reevaluated.upper_rmse, 1.25 * live_err.upper_rmse + 0.01);
  EXPECT_LT(reevaluated.lower_mae, 1.25 * live_err.lower_mae + 0.01);
}

// The head pose datagram (capture/pose) from the simulated headset reaches the frames.
TEST_F(RunCli, HeadPoseReachesTheSession) {
  Prepare();
  if (HasFatalFailure()) return;
  const int strain_port = FreePort(), camera_port = FreePort(), pose_port = FreePort();
  auto viewer = JoinAsViewer();
  ASSERT_TRUE(viewer.ok()) << viewer.message();
  const std::string run = Capture(
      "run --model user.model --face face.model --token p1.token --calibration w1.calib "
      "--quiet --strain udp://127.0.0.1:" +
      std::to_string(strain_port) + " --rgbd synthetic:7@127.0.0.1:" + std::to_string(camera_port) +
      " --pose udp://127.0.0.1:" + std::to_string(pose_port) + " --seconds 10 >run.out 2>run.err");
  std::thread live([&] { EXPECT_EQ(Sh(run), 0) << Slurp(dir_ / "run.err"); });
  WaitForText("run.err", "run: strain from ");  // The synthetic camera's person is made.
  std::thread person([&] {
    EXPECT_EQ(Sh(Capture("simulate --live --strain udp://127.0.0.1:" + std::to_string(strain_port) +
                         " --camera 127.0.0.1:" + std::to_string(camera_port) +
                         " --pose udp://127.0.0.1:" + std::to_string(pose_port) +
                         " --subject 0 --wearing 1 --duration 6 >sim.out 2>sim.err")),
              0)
        << Slurp(dir_ / "sim.err");
  });
  EXPECT_TRUE(WaitForFirstFrame(**viewer));
  int seen = 0, tracked = 0, turned = 0;
  for (int i = 0; i < 50; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    Frame f;
    if (!(*viewer)->Sample(1, client::Client::NowUs(), &f)) continue;
    ++seen;
    if (!(f.flags & kHeadPoseLost)) ++tracked;
    // The simulated head sways by up to 8 degrees and sits 1.6 m up.
    if (f.head.rotation_wxyz[0] < 0.99999f && std::abs(f.head.position_m[1] - 1.6f) < 1e-3f)
      ++turned;
  }
  person.join();
  live.join();
  (*viewer)->Close();
  EXPECT_GT(seen, 20);
  EXPECT_GT(tracked, seen / 2);
  EXPECT_GT(turned, seen / 2);
}

// Any ARKit curve file as the simulated person, here a Live Link Face take we did not make: the
// strain datagrams arrive at 100 Hz in real time and the truth is the take, resampled.
TEST_F(RunCli, SimulatesARecordedTakeLive) {
  const char* assets = std::getenv("FACECAST_ASSETS_REF");
  if (!assets || !fs::exists(assets)) GTEST_SKIP() << "FACECAST_ASSETS_REF absent";
  const fs::path take = fs::path(assets) / "curves/livelinkface/facial.csv";
  if (!fs::exists(take)) GTEST_SKIP() << take << " absent";
  strain::ReceiverOptions options;
  auto receiver = strain::StrainReceiver::Open(options);
  ASSERT_TRUE(receiver.ok()) << receiver.message();
  std::atomic<bool> person_done{false};
  std::thread person([&] {
    EXPECT_EQ(Sh(Capture("simulate --live --strain udp://127.0.0.1:" +
                         std::to_string((*receiver)->port()) + " --curves " + take.string() +
                         " --duration 2 --truth truth.csv >sim.out 2>sim.err")),
              0)
        << Slurp(dir_ / "sim.err");
    person_done = true;
  });
  // Everything the simulator sends, however long it takes to start (it loads and resamples the
  // take first: over 1.5 s beside a CPU hog) or stalls: until it has exited and the socket is
  // drained.
  strain::StrainSample sample;
  std::vector<double> arrival_s, device_s;
  const auto start = std::chrono::steady_clock::now();
  for (;;) {
    const bool exited = person_done.load();
    if ((*receiver)->Receive(std::chrono::milliseconds(100), &sample)) {
      arrival_s.push_back(std::chrono::duration<double>(sample.arrival - start).count());
      device_s.push_back(sample.device_time_us * 1e-6);
    } else if (exited) {
      break;
    }
  }
  person.join();
  ASSERT_EQ(arrival_s.size(), 200u);
  EXPECT_EQ((*receiver)->stats().lost, 0u);
  EXPECT_NEAR(device_s.back() - device_s.front(), 1.99, 1e-9);
  // Real time: the arrival clock follows the device clock. Each sample's lateness (arrival less
  // device time, against the least late one) is the scheduling delay of that moment; a simulator
  // sending as fast as it can would make it fall evenly over 2 s (median ~1 s). Judged by the
  // median over the 200 samples, so a few that a loaded machine delays cannot decide it.
  double earliest = 1e9;
  for (std::size_t i = 0; i < arrival_s.size(); ++i)
    earliest = std::min(earliest, arrival_s[i] - device_s[i]);
  std::vector<double> lateness;
  for (std::size_t i = 0; i < arrival_s.size(); ++i)
    lateness.push_back(arrival_s[i] - device_s[i] - earliest);
  std::nth_element(lateness.begin(), lateness.begin() + 100, lateness.end());
  std::printf("arrival span %.3f s for 1.99 s of take; median lateness %.1f ms\n",
              arrival_s.back() - arrival_s.front(), 1000 * lateness[100]);
  EXPECT_LT(lateness[100], 0.25);
  auto curves = LoadArkitCurves(take);
  ASSERT_TRUE(curves.ok()) << curves.message();
  auto truth = CsvTable::Load(dir_ / "truth.csv");
  ASSERT_TRUE(truth.ok()) << truth.message();
  ASSERT_EQ(truth->row_count(), 200u);
  int moving = 0;
  for (std::size_t r = 0; r < truth->row_count(); r += 17) {
    ChannelWeights want;
    curves->Sample(*truth->Number(r, 0), &want);
    for (int c = 0; c < kChannelCount; ++c) {
      const double got = *truth->Number(r, *truth->Column("x." + std::string(kChannels[c].name)));
      EXPECT_NEAR(got, want[c], 1e-3) << kChannels[c].name << " at row " << r;
      moving += got > 0.05 ? 1 : 0;
    }
  }
  EXPECT_GT(moving, 10);  // The take moves the face.
}

// What oscdump printed for one address: (receive time in seconds, the float), in order. oscdump
// stamps a message that came outside a bundle with its arrival time (NTP seconds.fraction in hex).
std::vector<std::pair<double, double>> OscdumpFloats(const std::string& text,
                                                     const std::string& address) {
  std::vector<std::pair<double, double>> out;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line);) {
    std::stringstream words(line);
    std::string stamp, at, types;
    double value = 0;
    if (!(words >> stamp >> at >> types >> value) || at != address || types != "f") continue;
    const std::size_t dot = stamp.find('.');
    if (dot == std::string::npos) continue;
    const double seconds =
        static_cast<double>(std::stoull(stamp.substr(0, dot), nullptr, 16)) +
        static_cast<double>(std::stoull(stamp.substr(dot + 1), nullptr, 16)) / 4294967296.0;
    out.emplace_back(seconds, value);
  }
  return out;
}

// A step signal (each value held until the next) sampled every `dt` from `t0`, `n` samples.
std::vector<double> Steps(const std::vector<std::pair<double, double>>& points, double t0,
                          double dt, int n) {
  std::vector<double> out;
  out.reserve(static_cast<std::size_t>(n));
  std::size_t i = 0;
  for (int k = 0; k < n; ++k) {
    const double t = t0 + k * dt;
    while (i + 1 < points.size() && points[i + 1].first <= t) ++i;
    out.push_back(points[i].second);
  }
  return out;
}

double Correlation(const std::vector<double>& a, const std::vector<double>& b, std::size_t from_a,
                   std::size_t from_b, std::size_t n) {
  double ma = 0, mb = 0;
  for (std::size_t k = 0; k < n; ++k) {
    ma += a[from_a + k];
    mb += b[from_b + k];
  }
  ma /= static_cast<double>(n);
  mb /= static_cast<double>(n);
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double x = a[from_a + k] - ma, y = b[from_b + k] - mb;
    sab += x * y;
    saa += x * x;
    sbb += y * y;
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0;
}

// run --vrchat-out: one's own capture drives one's own VRChat avatar. A foreign OSC receiver
// (liblo-tools' oscdump, standing in for VRChat on port 9000) gets the Unified Expressions
// parameters, at most 20 times a second, and JawOpen follows the simulated person's jaw.
TEST_F(RunCli, VrchatOutDrivesOurOwnAvatarFromTheLiveCapture) {
  if (std::system("command -v oscdump >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "liblo-tools' oscdump is not installed";
  Prepare();
  if (HasFatalFailure()) return;
  const int strain_port = FreePort(), camera_port = FreePort(), osc_port = FreePort();
  const pid_t dump = fork();
  if (dump == 0) {
    const std::string log = (dir_ / "oscdump.out").string();
    freopen(log.c_str(), "w", stdout);
    execlp("oscdump", "oscdump", "-L", std::to_string(osc_port).c_str(), nullptr);
    _exit(127);
  }
  const std::string run = Capture(
      "run --model user.model --face face.model --token p1.token --calibration w1.calib "
      "--strain udp://127.0.0.1:" +
      std::to_string(strain_port) + " --rgbd synthetic:7@127.0.0.1:" + std::to_string(camera_port) +
      " --vrchat-out 127.0.0.1:" + std::to_string(osc_port) + " --seconds 11 >run.out 2>run.err");
  std::thread live([&] { EXPECT_EQ(Sh(run), 0) << Slurp(dir_ / "run.err"); });
  WaitForText("run.err", "run: strain from ");  // The synthetic camera's person is made.
  EXPECT_EQ(Sh(Capture("simulate --live --strain udp://127.0.0.1:" + std::to_string(strain_port) +
                       " --camera 127.0.0.1:" + std::to_string(camera_port) +
                       " --truth truth.csv --subject 0 --wearing 1 --duration 7 >sim.out "
                       "2>sim.err")),
            0)
      << Slurp(dir_ / "sim.err");
  live.join();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(dump, SIGTERM);
  waitpid(dump, nullptr, 0);
  const std::string err = Slurp(dir_ / "run.err");
  const std::string osc = Slurp(dir_ / "oscdump.out");

  // Every parameter reached the receiver at least once (the first update sends them all).
  for (const bridge::MappedParameter& p : bridge::UnifiedExpressions())
    EXPECT_FALSE(OscdumpFloats(osc, "/avatar/parameters/FT/v2/" + std::string(p.name)).empty())
        << p.name << " never arrived:\n"
        << osc.substr(0, 2000);
  const auto jaw = OscdumpFloats(osc, "/avatar/parameters/FT/v2/JawOpen");
  ASSERT_GT(jaw.size(), 20u) << osc.substr(0, 2000) << err;
  // The rate limit: JawOpen goes out at most once per 1/20 s update. With the limit off (every
  // 60 Hz frame offered) the median gap was 30 ms and 7 % were under 25 ms, so the median is the
  // check; oscdump stamps on arrival, so a receiver that was late bunches a few (the share bound).
  const double span = jaw.back().first - jaw.front().first;
  std::vector<double> gaps;
  for (std::size_t i = 1; i < jaw.size(); ++i) gaps.push_back(jaw[i].first - jaw[i - 1].first);
  std::sort(gaps.begin(), gaps.end());
  const double short_share =
      static_cast<double>(std::lower_bound(gaps.begin(), gaps.end(), 0.025) - gaps.begin()) /
      static_cast<double>(gaps.size());
  std::printf("JawOpen: %zu messages over %.1f s, median gap %.1f ms, %.0f %% under 25 ms\n",
              jaw.size(), span, gaps[gaps.size() / 2] * 1e3, 100 * short_share);
  EXPECT_GE(gaps[gaps.size() / 2], 0.045);
  EXPECT_LT(short_share, 0.25);

  // JawOpen against the truth's jawOpen: both on a 50 ms grid, the best lag (the OSC clock is the
  // receiver's, the truth's the simulator's), then their correlation and ranges over the overlap.
  auto truth = CsvTable::Load(dir_ / "truth.csv");
  ASSERT_TRUE(truth.ok()) << truth.message();
  const auto column = truth->Column("x.jawOpen");
  ASSERT_TRUE(column.has_value());
  std::vector<std::pair<double, double>> truth_points;
  for (std::size_t r = 0; r < truth->row_count(); ++r)
    truth_points.emplace_back(*truth->Number(r, 0), *truth->Number(r, *column));
  constexpr double dt = 0.05;
  const int truth_n = static_cast<int>((truth_points.back().first - 1.0) / dt);
  const std::vector<double> want = Steps(truth_points, 1.0, dt, truth_n);  // After the pose lock.
  const std::vector<double> got =
      Steps(jaw, jaw.front().first, dt, static_cast<int>(span / dt) + 1);
  const std::size_t overlap = 100;  // 5 s.
  ASSERT_GT(want.size(), overlap);
  ASSERT_GT(got.size(), overlap) << err;
  double best = -2;
  std::size_t best_shift = 0;
  for (std::size_t shift = 0; shift + overlap <= got.size(); ++shift) {
    const double c = Correlation(got, want, shift, 0, std::min(overlap, want.size()));
    if (c > best) {
      best = c;
      best_shift = shift;
    }
  }
  const auto [got_min, got_max] =
      std::minmax_element(got.begin() + static_cast<long>(best_shift),
                          got.begin() + static_cast<long>(best_shift + overlap));
  const auto [want_min, want_max] = std::minmax_element(want.begin(), want.begin() + overlap);
  std::printf(
      "JawOpen vs truth over %zu samples: correlation %.3f at %.2f s into the stream; "
      "range %.3f..%.3f vs truth %.3f..%.3f\n",
      overlap, best, best_shift * dt, *got_min, *got_max, *want_min, *want_max);
  EXPECT_GT(best, 0.8);
  EXPECT_NEAR(*got_max, *want_max, 0.15);
  EXPECT_NEAR(*got_min, *want_min, 0.15);
  EXPECT_GT(*want_max - *want_min, 0.2);  // The simulated jaw moves: the check means something.

  // The status line counts the messages.
  EXPECT_NE(err.find("run: sending our face to VRChat at 127.0.0.1:" + std::to_string(osc_port)),
            std::string::npos)
      << err;
  EXPECT_NE(err.find(", vrchat-out 127.0.0.1:" + std::to_string(osc_port)), std::string::npos)
      << err;
  EXPECT_NE(err.find(" OSC messages ("), std::string::npos) << err;
  std::vector<std::string> status_lines;
  std::stringstream err_lines(err);
  for (std::string line; std::getline(err_lines, line);)
    if (line.rfind("run: strain ", 0) == 0) status_lines.push_back(line);
  if (!status_lines.empty()) std::printf("%s\n", status_lines[status_lines.size() / 2].c_str());
  // And the end of the run says how many went out: at least the JawOpen ones oscdump saw.
  const std::string out = Slurp(dir_ / "run.out");
  unsigned long long messages = 0, updates = 0;
  const std::size_t at = out.find("vrchat-out: ");
  ASSERT_NE(at, std::string::npos) << out;
  ASSERT_EQ(std::sscanf(out.c_str() + at, "vrchat-out: %llu OSC messages in %llu updates",
                        &messages, &updates),
            2)
      << out;
  std::printf("run: %llu OSC messages in %llu updates\n", messages, updates);
  EXPECT_GE(messages, jaw.size());
  EXPECT_GE(updates, jaw.size());

  // A bad destination: exit 2 and a reason naming the flag, before anything is opened.
  EXPECT_EQ(Sh(Capture("run --model user.model --face face.model --token p1.token --strain "
                       "udp://127.0.0.1:1 --rgbd synthetic:7 --vrchat-out vrchat.local:9000 "
                       ">bad.out 2>bad.err")),
            2);
  const std::string bad = Slurp(dir_ / "bad.err");
  EXPECT_NE(bad.find("--vrchat-out 'vrchat.local:9000': expected HOST:PORT"), std::string::npos)
      << bad;
  EXPECT_NE(bad.find("the port defaults to 9000"), std::string::npos) << bad;
  // A host alone: VRChat's port.
  Sh(
      Capture("run --model nothere.model --face face.model --token p1.token --strain "
              "udp://127.0.0.1:1 --rgbd synthetic:7 --vrchat-out localhost >bad.out 2>bad.err"));
  EXPECT_NE(Slurp(dir_ / "bad.err").find("sending our face to VRChat at 127.0.0.1:9000"),
            std::string::npos)
      << Slurp(dir_ / "bad.err");
}

TEST_F(RunCli, BadSourcesSayWhy) {
  Prepare();
  if (HasFatalFailure()) return;
  auto run = [&](const std::string& rest) {
    Sh(Capture("run --model user.model --face face.model --token p1.token " + rest +
               " >bad.out 2>bad.err"));
    return Slurp(dir_ / "bad.err");
  };
  const std::string udp = "udp://127.0.0.1:" + std::to_string(FreePort());
  // No such board: the serial reader's reason, naming the device.
  EXPECT_NE(run("--strain serial:/dev/ttyFACECAST9 --rgbd synthetic:7").find("/dev/ttyFACECAST9"),
            std::string::npos);
  EXPECT_NE(run("--strain tcp://1.2.3.4:5 --rgbd synthetic:7").find("expected udp://HOST:PORT"),
            std::string::npos);
  EXPECT_NE(run("--strain " + udp + " --rgbd kinect").find("expected openni2"), std::string::npos);
  // No camera here: OpenNI2's own reason.
  EXPECT_NE(run("--strain " + udp + " --rgbd openni2").find("--rgbd openni2: "), std::string::npos);
  EXPECT_NE(run("--strain " + udp + " --rgbd synthetic --save x.calib").find("--save needs"),
            std::string::npos);
  EXPECT_NE(run("--strain " + udp + " --rgbd synthetic --calibration nothere.calib")
                .find("nothere.calib"),
            std::string::npos);
  // A viewer's token: run says which role it needs, and exits 2.
  EXPECT_EQ(Sh(Capture("run --model user.model --face face.model --token viewer.token --strain " +
                       udp + " --rgbd synthetic:7 >bad.out 2>bad.err")),
            2);
  EXPECT_NE(Slurp(dir_ / "bad.err").find("this token is for role subscribe; run needs a publish"),
            std::string::npos)
      << Slurp(dir_ / "bad.err");
}

TEST_F(RunCli, CalibratesTheWearingLiveThenGoesLive) {
  Prepare();
  if (HasFatalFailure()) return;
  const int strain_port = FreePort(), camera_port = FreePort();
  const std::string run = Capture(
      "run --model user.model --face face.model --token p1.token --calibrate --save "
      "live.calib --quiet --strain udp://127.0.0.1:" +
      std::to_string(strain_port) + " --rgbd synthetic:7@127.0.0.1:" + std::to_string(camera_port) +
      " --seconds 36 >run.out 2>run.err");
  std::thread live([&] { EXPECT_EQ(Sh(run), 0) << Slurp(dir_ / "run.err"); });
  WaitForText("run.err", "run: strain from ");  // The synthetic camera's person is made.
  EXPECT_EQ(Sh(Capture("simulate --live --sequence-first --strain udp://127.0.0.1:" +
                       std::to_string(strain_port) +
                       " --camera 127.0.0.1:" + std::to_string(camera_port) +
                       " --subject 0 --wearing 1 --duration 5 >sim.out 2>sim.err")),
            0);
  live.join();
  const std::string err = Slurp(dir_ / "run.err");
  EXPECT_NE(err.find("calibrate: pose 7/11: the LEFT brow raised"), std::string::npos) << err;
  EXPECT_NE(err.find("before"), std::string::npos) << err;
  EXPECT_NE(err.find("live now"), std::string::npos) << err;
  auto model = strain::LoadUserModel(dir_ / "user.model");
  auto live_calib = strain::LoadCalibration(dir_ / "live.calib");
  ASSERT_TRUE(live_calib.ok()) << live_calib.message();
  EXPECT_TRUE(strain::CheckCalibrationMatches(*model, *live_calib, "live.calib").ok());
  EXPECT_GT(live_calib->log_likelihood, live_calib->uncalibrated_log_likelihood);
  // The live calibration maps this wearing about as well as the offline one of another take.
  ASSERT_EQ(Sh(Capture("map --model user.model --calibration live.calib --recording "
                       "w1/performance.csv --out by_live.csv >/dev/null 2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("map --model user.model --calibration w1.calib --recording "
                       "w1/performance.csv --out by_offline.csv >/dev/null 2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("map --model user.model --recording w1/performance.csv --out "
                       "uncalibrated.csv >/dev/null 2>&1")),
            0);
  const Errors by_live = Compare(dir_ / "by_live.csv", dir_ / "w1/performance.csv", 0);
  const Errors by_offline = Compare(dir_ / "by_offline.csv", dir_ / "w1/performance.csv", 0);
  const Errors uncalibrated = Compare(dir_ / "uncalibrated.csv", dir_ / "w1/performance.csv", 0);
  std::printf("upper RMSE: live calibration %.4f, offline calibration %.4f, none %.4f\n",
              by_live.upper_rmse, by_offline.upper_rmse, uncalibrated.upper_rmse);
  EXPECT_LT(by_live.upper_rmse, 1.3 * by_offline.upper_rmse + 0.01);
  EXPECT_LT(by_live.upper_rmse, 0.5 * uncalibrated.upper_rmse);
}

}  // namespace
}  // namespace facecast::capture::live
