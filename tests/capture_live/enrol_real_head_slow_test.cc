// `enrol` on a real scanned ARKit head we did not make (Face Cap's facecap_plain,
// FACECAST_ASSETS_REF; skipped without it), through the command lines as a user runs it: the
// simulated person (`simulate --live --enrolment`) performs the script with the head's own
// targets in front of the outside camera (`enrol --rgbd synthetic:HEAD.glb@HOST:PORT`), enrol
// personalises, trains and rigs; then `run` with the FACE.model and ME.model it wrote tracks a Live
// Link take on the same head through the headset, against the simulator's truth. The rigging's
// effect on the same recorded frames: `track` with the rigged FACE.model, the same personalisation
// unrigged (the report's `personalize` command without --examples) and the head's own rig.
// Labelled slow: about 2.5 minutes of real time (the enrolment is performed in real time).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <regex>
#include <string>
#include <thread>

#include "facecast/capture/face/personalize.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/strain/model.h"
#include "real_head_cli_fixture.h"

namespace facecast::capture::live {
namespace {

namespace fs = std::filesystem;
using cli_testing::Compare;
using cli_testing::Errors;
using cli_testing::FreePort;
using cli_testing::Slurp;
using real_head_testing::Describe;
using real_head_testing::JudgeLowerFace;
using real_head_testing::LowerFace;
using real_head_testing::RealHeadCli;

// As the library-path test (enrol_rigging_measure.h) performs the script: 1.5 s holds eased in
// over 0.25 s, then a 6 s calibration sequence.
constexpr const char* kTiming = " --countdown 0.5 --hold 1.5 --rest 0.5 --sequence-seconds 6";

// The largest channel's mean over `csv`'s rows (a still neutral face tracked).
double NeutralLargest(const fs::path& csv) {
  auto t = CsvTable::Load(csv);
  EXPECT_TRUE(t.ok()) << t.message();
  if (!t.ok() || t->row_count() == 0) return 1.0;
  double largest = 0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    const auto col = t->Column("b." + std::string(kChannels[c].name));
    if (!col) continue;
    double mean = 0;
    for (std::size_t r = 0; r < t->row_count(); ++r) mean += *t->Number(r, *col);
    largest = std::max(largest, mean / t->row_count());
  }
  return largest;
}

// Per upper channel, `estimate`'s x.<name> against `truth`'s at the same t (device microseconds),
// from `skip_s`: "name RMSE/correlation" pairs on one line.
std::string UpperChannels(const fs::path& estimate, const fs::path& truth, double skip_s) {
  auto e = CsvTable::Load(estimate);
  auto t = CsvTable::Load(truth);
  if (!e.ok() || !t.ok()) return "(unreadable)";
  std::map<long long, std::size_t> at;
  for (std::size_t r = 0; r < t->row_count(); ++r) at[std::llround(*t->Number(r, 0) * 1e6)] = r;
  std::string out;
  for (int c = 0; c < kFirstLowerChannel; ++c) {
    const std::string name = "x." + std::string(kChannels[c].name);
    const auto ec = e->Column(name), tc = t->Column(name);
    if (!ec || !tc) continue;
    double n = 0, sg = 0, sw = 0, sgg = 0, sww = 0, sgw = 0, sq = 0;
    for (std::size_t r = 0; r < e->row_count(); ++r) {
      const double time = *e->Number(r, 0);
      auto it = at.find(std::llround(time * 1e6));
      if (time < skip_s || it == at.end()) continue;
      const double g = *e->Number(r, *ec), w = *t->Number(it->second, *tc);
      n += 1;
      sg += g;
      sw += w;
      sgg += g * g;
      sww += w * w;
      sgw += g * w;
      sq += (g - w) * (g - w);
    }
    if (n < 2) continue;
    const double cov = sgw / n - sg * sw / (n * n), vg = sgg / n - sg * sg / (n * n),
                 vw = sww / n - sw * sw / (n * n);
    char cell[96];
    std::snprintf(cell, sizeof cell, " %.3f/%.2f", std::sqrt(sq / n),
                  vg > 0 && vw > 0 ? cov / std::sqrt(vg * vw) : 0.0);
    out += " " + std::string(kChannels[c].name) + cell;
  }
  return out;
}

TEST_F(RealHeadCli, EnrolledOnARealHeadThenLiveAgainstTheTruth) {
  const double load_before = real_head_testing::LoadAverage();
  // 1. enrol: the real head in front of the outside camera, performing the script.
  const int strain = FreePort(), camera = FreePort(), pose = FreePort();
  const std::string ports = " --strain udp://127.0.0.1:" + std::to_string(strain);
  int enrolled = -1;
  std::thread enrol([&] {
    enrolled =
        Sh(Capture("enrol" + ports + " --rgbd " + Synthetic(camera) +
                   " --pose udp://127.0.0.1:" + std::to_string(pose) +
                   " --out me --record enrolled --quiet" + kTiming + " >enrol.out 2>enrol.err"));
  });
  std::this_thread::sleep_for(std::chrono::seconds(3));  // The head is loaded, the ports bound.
  ASSERT_EQ(Sh(Capture("simulate --live --enrolment" + ports + " --camera 127.0.0.1:" +
                       std::to_string(camera) + " --pose udp://127.0.0.1:" + std::to_string(pose) +
                       " --truth enrol_truth.csv --ramp 0.25" + kTiming + " >esim.out 2>esim.err")),
            0)
      << Slurp(dir_ / "esim.err");
  enrol.join();
  ASSERT_EQ(enrolled, 0) << Slurp(dir_ / "enrol.err");
  const std::string err = Slurp(dir_ / "enrol.err");
  EXPECT_NE(err.find("enrol: preparing the synthetic camera (" + assets_.head.string() +
                     ", outside the headset)"),
            std::string::npos)
      << err;
  const std::string report = Slurp(dir_ / "me/report.txt");
  EXPECT_NE(report.find("rigged; per alternation (mm):"), std::string::npos) << report;
  auto face = face::LoadPersonalFace(dir_ / "me/FACE.model");
  ASSERT_TRUE(face.ok()) << face.message();
  ASSERT_TRUE(strain::LoadUserModel(dir_ / "me/ME.model").ok());
  // The counts: camera frames, and each hold's example frames (prompts.csv: one row per hold).
  auto recorded = face::SequenceReader::Open(dir_ / "enrolled/rgbd");
  ASSERT_TRUE(recorded.ok()) << recorded.message();
  auto prompts = CsvTable::Load(dir_ / "enrolled/rgbd/prompts.csv");
  ASSERT_TRUE(prompts.ok()) << prompts.message();
  int fewest = 1000, most = 0;
  for (std::size_t r = 0; r < prompts->row_count(); ++r) {
    const int n = static_cast<int>(*prompts->Number(r, 1) - *prompts->Number(r, 0) + 1);
    fewest = std::min(fewest, n);
    most = std::max(most, n);
  }
  std::smatch residual;
  const bool has_residual =
      std::regex_search(report, residual,
                        std::regex("residual ([0-9.]+) mm with the transferred expressions -> "
                                   "([0-9.]+) mm rigged"));
  ASSERT_TRUE(has_residual) << report;
  const Errors reference = Compare(dir_ / "me/enrolment.csv", dir_ / "enrol_truth.csv", 1.0);
  std::printf(
      "enrol on facecap_plain: %d camera frames, %zu holds with examples (%d-%d frames each); "
      "examples' residual %s -> %s mm; the reference it trained on: upper RMSE %.4f, lower MAE "
      "%.4f over %d samples\n",
      (*recorded)->frame_count(), prompts->row_count(), fewest, most, residual[1].str().c_str(),
      residual[2].str().c_str(), reference.upper_rmse, reference.lower_mae, reference.rows);
  // The upper face's reference per channel (RMSE/correlation): on this head the personalised
  // generic face's transferred brows do not follow its own (browInnerUp anti-correlated, README).
  std::printf("  the reference per upper channel:%s\n",
              UpperChannels(dir_ / "me/enrolment.csv", dir_ / "enrol_truth.csv", 1.0).c_str());
  EXPECT_EQ(prompts->row_count(), 20u);
  EXPECT_GE(fewest, 3);
  EXPECT_LT(std::stod(residual[2].str()), std::stod(residual[1].str()));
  // The upper face's reference is the full-face tracker's on the personalised generic face, whose
  // transferred brows are not this head's own (0.20 here against 0.09 on our avatar 7).
  EXPECT_LT(reference.upper_rmse, 0.3);
  EXPECT_LT(reference.lower_mae, 0.12);

  // 2. run with what enrol wrote: a new wearing, calibrated offline; facial.csv on the same head
  //    through the headset.
  ASSERT_EQ(Sh(Capture("simulate --out w1 --subject 0 --wearing 1 --duration 5 >/dev/null 2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("calibrate --model me/ME.model --recording w1/sequence.csv --out w1.calib "
                       ">/dev/null 2>&1")),
            0);
  ASSERT_EQ(RunLive("--model me/ME.model --face me/FACE.model --calibration w1.calib", 33, 30), 0)
      << Slurp(dir_ / "run.err");
  const Errors published = Compare(dir_ / "rec/coefficients.csv", dir_ / "truth.csv", 1.0);
  const LowerFace published_lower =
      JudgeLowerFace(dir_ / "rec/coefficients.csv", "x.", dir_ / "truth.csv", 1.0);
  const LowerFace tracked = JudgeLowerFace(dir_ / "rec/strain.csv", "b.", dir_ / "truth.csv", 1.0);

  // 3. The rigging's effect on the frames run saw: the same personalisation unrigged, and the
  //    head's own rig.
  std::smatch command;
  ASSERT_TRUE(std::regex_search(report, command,
                                std::regex("personalize --sequence (\\S+) --first-frame (\\d+) "
                                           "--frames (\\d+) --outside-camera-cm (\\S+)")))
      << report;
  ASSERT_EQ(
      Sh(Capture("personalize --sequence " + command[1].str() + " --first-frame " +
                 command[2].str() + " --frames " + command[3].str() + " --outside-camera-cm " +
                 command[4].str() + " --out unrigged.model >p.out 2>p.err")),
      0)
      << Slurp(dir_ / "p.err");
  ASSERT_EQ(Sh(Capture("render --avatar " + assets_.head.string() +
                       " --neutral --frames 30 --seed 5 --out neutral >/dev/null 2>&1")),
            0);
  struct Model {
    const char* name;
    std::string path;
    LowerFace take, first;  // The whole take; its first 10 s (as enrol_rigging_real_test).
    double neutral = 0;
  };
  Model models[] = {{"rigged (enrol's FACE.model)", "me/FACE.model", {}, {}, 0},
                    {"unrigged (the same personalisation)", "unrigged.model", {}, {}, 0},
                    {"the head's own rig", assets_.head.string(), {}, {}, 0}};
  int index = 0;
  for (Model& m : models) {
    const std::string take = "take" + std::to_string(index) + ".csv";
    const std::string still = "still" + std::to_string(index++) + ".csv";
    ASSERT_EQ(Sh(Capture("track --face " + m.path + " --sequence rec/rgbd --no-landmarks --out " +
                         take + " >/dev/null 2>&1")),
              0)
        << m.name;
    ASSERT_EQ(Sh(Capture("track --face " + m.path + " --sequence neutral --no-landmarks --out " +
                         still + " >/dev/null 2>&1")),
              0)
        << m.name;
    m.take = JudgeLowerFace(dir_ / take, "b.", dir_ / "truth.csv", 1.0);
    m.first = JudgeLowerFace(dir_ / take, "b.", dir_ / "truth.csv", 1.0, 11.0);
    m.neutral = NeutralLargest(dir_ / still);
  }
  auto run_frames = face::SequenceReader::Open(dir_ / "rec/rgbd");
  ASSERT_TRUE(run_frames.ok()) << run_frames.message();
  std::printf(
      "run with the enrolled models (facial.csv 30 s, wearing 1, %d camera frames, load %.1f -> "
      "%.1f): published upper RMSE %.4f, %s; the camera's b: %s\n",
      (*run_frames)->frame_count(), load_before, real_head_testing::LoadAverage(),
      published.upper_rmse, Describe(published_lower).c_str(), Describe(tracked).c_str());
  for (const Model& m : models)
    std::printf(
        "  run's frames tracked offline with %s: %s; its first 10 s: RMSE %.4f, correlation %.3f "
        "(%d); neutral largest %.3f\n",
        m.name, Describe(m.take).c_str(), m.first.rmse, m.first.correlation, m.first.moving,
        m.neutral);
  // Bounds with room for this loaded machine; the figures are in capture/live/README.md.
  // (At load 10-11 the camera ran at 10 frames a second: b 0.152, own rig offline 0.072.)
  EXPECT_GT((*run_frames)->frame_count(), 150);
  EXPECT_LT(published.upper_rmse, 0.25);
  EXPECT_LT(tracked.rmse, 0.2);
  // The rigging helps on this head, as through enrol's library path (0.120 -> 0.076 there).
  EXPECT_LT(models[0].take.rmse, models[1].take.rmse - 0.01);
  EXPECT_LT(models[0].neutral, 0.2);
  // The true rig stays the floor.
  EXPECT_LT(models[2].take.rmse, models[0].take.rmse);
}

}  // namespace
}  // namespace facecast::capture::live
