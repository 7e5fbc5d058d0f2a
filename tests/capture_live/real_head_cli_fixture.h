// What the real-head command-line tests share (enrol_real_head_cli_test.cc, its slow sibling
// enrol_real_head_slow_test.cc): a real scanned ARKit head we did not make (Face Cap,
// FACECAST_ASSETS_REF) as the synthetic camera's person (`--rgbd synthetic:HEAD.glb@HOST:PORT`),
// a Live Link Face take as its performance, and the lower face of a CSV judged against the
// simulator's truth.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "facecast/shared/channels.h"
#include "facecast/shared/csv.h"
#include "live_cli_fixture.h"

namespace facecast::capture::live::real_head_testing {

namespace fs = std::filesystem;

// FACECAST_ASSETS_REF's facecap_plain head and facial.csv take; empty when either is absent.
struct RealHeadAssets {
  fs::path head, take, root;
  bool ok() const { return !head.empty(); }
};
inline RealHeadAssets FindRealHeadAssets() {
  RealHeadAssets a;
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  if (!ref) return a;
  const fs::path root = ref;
  const fs::path head = root / "gltf/facecap/facecap_plain.glb";
  const fs::path take = root / "curves/livelinkface/facial.csv";
  if (!fs::exists(head) || !fs::exists(take)) return a;
  a.head = head;
  a.take = take;
  a.root = root;
  return a;
}

struct LowerFace {
  double rmse = 0;         // Over the 20 lower channels and every row used.
  double correlation = 0;  // Mean over the channels that move (truth sd > 0.01).
  int moving = 0;          // How many channels that is.
  int rows = 0;
};

// The lower face in `estimate`'s columns `<prefix><name>` (prefix "b." for a tracked track or
// strain.csv, "x." for coefficients.csv) against `truth` (t,x.<name>, linearly interpolated at each
// estimate row's t); only rows from `skip_s` (the camera's pose lock, the first frames) to
// `until_s`.
inline LowerFace JudgeLowerFace(const fs::path& estimate, const std::string& prefix,
                                const fs::path& truth, double skip_s, double until_s = 1e9) {
  LowerFace out;
  auto e = CsvTable::Load(estimate);
  auto t = CsvTable::Load(truth);
  EXPECT_TRUE(e.ok()) << e.message();
  EXPECT_TRUE(t.ok()) << t.message();
  if (!e.ok() || !t.ok() || t->row_count() < 2) return out;
  std::vector<double> truth_t(t->row_count());
  for (std::size_t r = 0; r < t->row_count(); ++r) truth_t[r] = *t->Number(r, 0);
  std::vector<std::vector<double>> got(kChannelCount), want(kChannelCount);
  for (std::size_t r = 0; r < e->row_count(); ++r) {
    const double time = *e->Number(r, 0);
    if (time < skip_s || time > until_s || time > truth_t.back()) continue;
    const std::size_t hi = static_cast<std::size_t>(
        std::upper_bound(truth_t.begin(), truth_t.end(), time) - truth_t.begin());
    const std::size_t b = std::clamp<std::size_t>(hi, 1, truth_t.size() - 1), a = b - 1;
    const double w = std::clamp((time - truth_t[a]) / (truth_t[b] - truth_t[a]), 0.0, 1.0);
    for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
      const std::string name(kChannels[c].name);
      const auto ec = e->Column(prefix + name);
      const auto tc = t->Column("x." + name);
      EXPECT_TRUE(ec.has_value() && tc.has_value()) << name;
      if (!ec || !tc) return out;
      got[c].push_back(*e->Number(r, *ec));
      want[c].push_back((1 - w) * *t->Number(a, *tc) + w * *t->Number(b, *tc));
    }
    ++out.rows;
  }
  if (out.rows < 2) return out;
  double sq = 0, correlation = 0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    double mg = 0, mw = 0;
    for (int i = 0; i < out.rows; ++i) {
      sq += std::pow(got[c][i] - want[c][i], 2);
      mg += got[c][i] / out.rows;
      mw += want[c][i] / out.rows;
    }
    double sgw = 0, sgg = 0, sww = 0;
    for (int i = 0; i < out.rows; ++i) {
      sgw += (got[c][i] - mg) * (want[c][i] - mw);
      sgg += (got[c][i] - mg) * (got[c][i] - mg);
      sww += (want[c][i] - mw) * (want[c][i] - mw);
    }
    if (std::sqrt(sww / out.rows) <= 0.01) continue;  // Does not move: no correlation to speak of.
    ++out.moving;
    correlation += sgg > 0 ? sgw / std::sqrt(sgg * sww) : 0.0;
  }
  out.rmse = std::sqrt(sq / (out.rows * kLowerChannelCount));
  out.correlation = out.moving > 0 ? correlation / out.moving : 0.0;
  return out;
}

inline std::string Describe(const LowerFace& f) {
  char line[160];
  std::snprintf(line, sizeof line,
                "lower RMSE %.4f, correlation %.3f over %d moving channels (%d rows)", f.rmse,
                f.correlation, f.moving, f.rows);
  return line;
}

// The machine's 1-minute load average (/proc/loadavg), for the printed figures.
inline double LoadAverage() {
  std::FILE* f = std::fopen("/proc/loadavg", "r");
  double load = -1;
  if (f) {
    if (std::fscanf(f, "%lf", &load) != 1) load = -1;
    std::fclose(f);
  }
  return load;
}

// A test in its own folder with the binaries (cli_testing::LiveCliTest), the real head's assets,
// and the quick strain side: a per-user model trained on 20 s of the simulated subject 0 and a
// calibration of wearing 1 (what `run` needs besides the face; the upper face is not this test's
// subject).
class RealHeadCli : public cli_testing::LiveCliTest {
 protected:
  RealHeadCli() : LiveCliTest("facecast_real_head_cli_") {}
  void SetUp() override {
    LiveCliTest::SetUp();
    if (IsSkipped()) return;
    assets_ = FindRealHeadAssets();
    if (!assets_.ok()) GTEST_SKIP() << "FACECAST_ASSETS_REF's facecap head or facial.csv absent";
  }
  // The camera's person: the real head, its scene stream from `simulate --live` on `port`.
  std::string Synthetic(int port) const {
    return "synthetic:" + assets_.head.string() + "@127.0.0.1:" + std::to_string(port);
  }
  // `run` with `models` (--model/--face/--calibration ...) on the real head for `seconds`, and the
  // simulated person (subject 0, wearing 1) performing facial.csv for `take_seconds`; the truth in
  // truth.csv, run's recording in rec/. Returns run's exit code.
  int RunLive(const std::string& models, double seconds, double take_seconds) {
    StartServer("real", {"1 --role publish --out p1.token"});
    if (HasFatalFailure()) return -1;
    const int strain = cli_testing::FreePort(), camera = cli_testing::FreePort();
    int code = -1;
    std::thread live([&] {
      code = Sh(Capture(
          "run " + models + " --token p1.token --quiet --no-landmarks --strain udp://127.0.0.1:" +
          std::to_string(strain) + " --rgbd " + Synthetic(camera) + " --record rec --seconds " +
          std::to_string(seconds) + " >run.out 2>run.err"));
    });
    WaitForText("run.err", "run: strain from ");  // The head is loaded, the ports bound.
    EXPECT_EQ(
        Sh(Capture("simulate --live --strain udp://127.0.0.1:" + std::to_string(strain) +
                   " --camera 127.0.0.1:" + std::to_string(camera) +
                   " --truth truth.csv --subject 0 --wearing 1 --curves " + assets_.take.string() +
                   " --duration " + std::to_string(take_seconds) + " >sim.out 2>sim.err")),
        0)
        << cli_testing::Slurp(dir_ / "sim.err");
    live.join();
    return code;
  }
  RealHeadAssets assets_;
};

}  // namespace facecast::capture::live::real_head_testing
