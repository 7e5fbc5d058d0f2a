// facecast-capture's upper-face subcommands end to end, as scripts use them: real files, real
// processes, real UDP on loopback. Finds the binary through FACECAST_BIN_DIR.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "facecast/capture/strain/acquisition.h"
#include "facecast/capture/strain/recording.h"
#include "facecast/shared/arkit_curves.h"

namespace facecast::capture::strain {
namespace {

namespace fs = std::filesystem;

struct Outcome {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string Slurp(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* bin = std::getenv("FACECAST_BIN_DIR");
    if (!bin) GTEST_SKIP() << "FACECAST_BIN_DIR not set";
    binary_ = fs::path(bin) / "facecast-capture";
    if (!fs::exists(binary_)) GTEST_SKIP() << binary_ << " not built";
    dir_ = fs::temp_directory_path() /
           ("facecast_strain_cli_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }

  Outcome Capture(const std::string& args) {
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    const std::string command =
        binary_.string() + " " + args + " >" + out.string() + " 2>" + err.string();
    const int status = std::system(command.c_str());
    Outcome r;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = Slurp(out);
    r.err = Slurp(err);
    return r;
  }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }

  // Simulates A at wearings 0 and 1 and trains A's model.
  void Prepare() {
    ASSERT_EQ(Capture("simulate --out " + P("w0") + " --duration 60").exit_code, 0);
    ASSERT_EQ(Capture("simulate --out " + P("w1") + " --wearing 1 --duration 30").exit_code, 0);
    Outcome train = Capture("train --recording " + P("w0/performance.csv") + " --reference " +
                            P("w0/sequence.csv") + " --out " + P("a.model"));
    ASSERT_EQ(train.exit_code, 0) << train.err;
  }

  // Runs `map --listen` on a free loopback port with `map_args` (output live.csv, log live.err,
  // 300 samples), streams wearing 2 for 5 s at 5x speed into it (`simulate --out STREAM_DIR`), and
  // returns the mapper's exit code, or -1 when it did not exit normally.
  int MapLive(const std::string& map_args, const std::string& stream_dir) {
    // A free port on loopback (bound and released; the receiver binds it a moment later).
    auto probe = StrainReceiver::Open({});
    EXPECT_TRUE(probe.ok());
    if (!probe.ok()) return -1;
    const std::string endpoint = "127.0.0.1:" + std::to_string((*probe)->port());
    probe->reset();
    const std::string listen = binary_.string() + " map " + map_args + " --listen " + endpoint +
                               " --samples 300 --timeout-ms 10000 --out " + P("live.csv") + " 2>" +
                               P("live.err");
    FILE* mapper = popen(listen.c_str(), "r");
    EXPECT_NE(mapper, nullptr);
    if (!mapper) return -1;
    // Wait until it listens (its first progress line), then stream.
    for (int i = 0; i < 100 && Slurp(P("live.err")).find("listening") == std::string::npos; ++i) {
      usleep(50000);
    }
    Outcome stream = Capture("simulate --out " + P(stream_dir) +
                             " --wearing 2 --duration 5 --stream " + endpoint + " --speed 5");
    EXPECT_EQ(stream.exit_code, 0) << stream.err;
    const int status = pclose(mapper);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  fs::path binary_;
  fs::path dir_;
};

double UpperRmse(const std::string& mapped_path, const std::string& truth_path) {
  auto mapped = CsvTable::Load(mapped_path);
  auto truth = LoadRecording(truth_path);
  EXPECT_TRUE(mapped.ok() && truth.ok());
  double sum = 0;
  for (std::size_t r = 0; r < mapped->row_count(); ++r) {
    for (int c = 0; c < kUpperChannelCount; ++c) {
      const double x = *mapped->Number(r, *mapped->Column(FaceColumn(c)));
      sum += (x - truth->face[r](c)) * (x - truth->face[r](c));
    }
  }
  return std::sqrt(sum / (mapped->row_count() * kUpperChannelCount));
}

TEST_F(Cli, EveryCommandHasHelp) {
  for (const char* command : {"simulate", "train", "calibrate", "map", "evaluate"}) {
    Outcome r = Capture(std::string(command) + " --help");
    EXPECT_EQ(r.exit_code, 0) << command;
    EXPECT_NE(r.out.find("Usage: facecast-capture " + std::string(command)), std::string::npos)
        << r.out;
  }
}

TEST_F(Cli, SimulateTrainCalibrateMapLowersTheError) {
  Prepare();
  Outcome cal = Capture("calibrate --model " + P("a.model") + " --recording " +
                        P("w1/sequence.csv") + " --out " + P("a1.calib"));
  ASSERT_EQ(cal.exit_code, 0) << cal.err;
  EXPECT_NE(cal.out.find("full transform (chosen by length)"), std::string::npos) << cal.out;
  EXPECT_NE(cal.err.find("start moment-matched"), std::string::npos) << cal.err;
  Outcome mapped = Capture("map --model " + P("a.model") + " --calibration " + P("a1.calib") +
                           " --recording " + P("w1/performance.csv") + " --out " + P("cal.csv"));
  ASSERT_EQ(mapped.exit_code, 0) << mapped.err;
  Outcome raw = Capture("map --model " + P("a.model") + " --recording " + P("w1/performance.csv") +
                        " --out " + P("raw.csv"));
  ASSERT_EQ(raw.exit_code, 0) << raw.err;
  auto table = CsvTable::Load(P("cal.csv"));
  ASSERT_TRUE(table.ok()) << table.message();
  ASSERT_EQ(table->column_count(), static_cast<std::size_t>(kChannelCount + 1));
  EXPECT_EQ(table->header()[0], "t");
  const double calibrated = UpperRmse(P("cal.csv"), P("w1/performance.csv"));
  const double uncalibrated = UpperRmse(P("raw.csv"), P("w1/performance.csv"));
  std::printf("upper RMSE calibrated %.4f, uncalibrated %.4f\n", calibrated, uncalibrated);
  EXPECT_LT(calibrated, 0.5 * uncalibrated);
  // map reports the same accuracy itself (the recording has x.* ground truth).
  for (const auto& [run, expected] :
       {std::pair{&mapped, calibrated}, std::pair{&raw, uncalibrated}}) {
    double upper = -1, lower = -1, all = -1;
    const auto at = run->out.find("accuracy against the recording's x.* ground truth");
    ASSERT_NE(at, std::string::npos) << run->out;
    ASSERT_EQ(std::sscanf(run->out.c_str() + at,
                          "accuracy against the recording's x.* ground truth: RMSE upper face %lf, "
                          "lower face %lf, all %lf",
                          &upper, &lower, &all),
              3)
        << run->out;
    EXPECT_NEAR(upper, expected, 1e-4);
    EXPECT_GE(lower, 0.0);
    EXPECT_LE(std::min(upper, lower), all + 1e-9);
    EXPECT_LE(all, std::max(upper, lower) + 1e-9);
  }
  // A restricted form on request, and said so.
  Outcome bias = Capture("calibrate --model " + P("a.model") + " --recording " +
                         P("w1/sequence.csv") + " --out " + P("b.calib") + " --form bias");
  ASSERT_EQ(bias.exit_code, 0) << bias.err;
  EXPECT_NE(bias.out.find("bias transform (forced)"), std::string::npos) << bias.out;
}

TEST_F(Cli, BadInputsFailWithOneLineReasons) {
  Prepare();
  auto expect_failure = [&](const std::string& args, const std::string& reason) {
    Outcome r = Capture(args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_NE(r.err.find(reason), std::string::npos) << args << "\n" << r.err;
    // The reason is the last line, and it is one line.
    EXPECT_EQ(r.err.back(), '\n');
  };
  // Missing required column; a non-number; a NaN.
  std::string text = Slurp(P("w1/sequence.csv"));
  {
    std::ofstream(P("no_s3.csv")) << [&] {
      std::string t = text;
      t.replace(t.find(",s3,"), 4, ",q3,");
      return t;
    }();
    // Line 3, column s0 (the second cell) replaced.
    auto with_cell = [&](const std::string& cell) {
      std::string t = text;
      const std::size_t line3 = t.find('\n', t.find('\n') + 1) + 1;
      const std::size_t begin = t.find(',', line3) + 1;
      t.replace(begin, t.find(',', begin) - begin, cell);
      return t;
    };
    std::ofstream(P("bad_number.csv")) << with_cell("x1");
    std::ofstream(P("nan.csv")) << with_cell("nan");
  }
  // A ridge penalty and cross-validation of the penalty contradict each other.
  expect_failure("train --recording " + P("w1/sequence.csv") + " --reference " +
                     P("w1/sequence.csv") + " --out " + P("x.model") +
                     " --ridge 0.01 --cross-validate",
                 "--ridge and --cross-validate exclude each other");
  const std::string cal =
      "calibrate --model " + P("a.model") + " --out " + P("x.calib") + " --recording ";
  expect_failure(cal + P("no_s3.csv"), "missing required column 's3'");
  expect_failure(cal + P("bad_number.csv"), "bad_number.csv:3: column 's0': expected a number");
  expect_failure(cal + P("nan.csv"), "nan.csv:3: column 's0': expected a finite number");
  // Too short.
  {
    std::ofstream out(P("short.csv"));
    std::size_t pos = 0;
    for (int line = 0; line < 31; ++line) pos = text.find('\n', pos) + 1;
    out << text.substr(0, pos);
  }
  expect_failure(cal + P("short.csv"), "too short");
  // A disconnected gauge (at the rail) and a stuck one (constant).
  {
    auto rec = LoadRecording(P("w1/sequence.csv"));
    ASSERT_TRUE(rec.ok());
    Recording rail = *rec, stuck = *rec;
    for (std::size_t i = 100; i < rail.size(); ++i) rail.volts[i](2) = 0.0970;
    for (auto& v : stuck.volts) v(6) = 1e-4;
    ASSERT_TRUE(SaveRecording(P("rail.csv"), rail).ok());
    ASSERT_TRUE(SaveRecording(P("stuck.csv"), stuck).ok());
  }
  expect_failure(cal + P("rail.csv"), "rail.csv:102: column 's2'");
  expect_failure(cal + P("rail.csv"), "disconnected");
  expect_failure(cal + P("stuck.csv"), "gauge s6 is constant");
  // A corrupt model; a calibration of another model; a missing file; a bad flag.
  {
    std::string model = Slurp(P("a.model"));
    model[model.find("offset ") + 8] ^= 1;
    std::ofstream(P("corrupt.model")) << model;
  }
  expect_failure("calibrate --model " + P("corrupt.model") + " --recording " +
                     P("w1/sequence.csv") + " --out " + P("x.calib"),
                 "checksum mismatch");
  ASSERT_EQ(Capture("train --recording " + P("w1/performance.csv") + " --reference " +
                    P("w1/sequence.csv") + " --out " + P("other.model"))
                .exit_code,
            0);
  ASSERT_EQ(Capture("calibrate --model " + P("other.model") + " --recording " +
                    P("w1/sequence.csv") + " --out " + P("other.calib"))
                .exit_code,
            0);
  expect_failure("map --model " + P("a.model") + " --calibration " + P("other.calib") +
                     " --recording " + P("w1/performance.csv") + " --out " + P("x.csv"),
                 "made for model");
  expect_failure("train --recording " + P("absent.csv") + " --reference " + P("w1/sequence.csv") +
                     " --out " + P("x.model"),
                 "absent.csv");
  expect_failure("train --recording " + P("w1/sequence.csv"), "missing required flag --reference");
  expect_failure("calibrate --model " + P("a.model") + " --recording " + P("w1/sequence.csv") +
                     " --out " + P("x.calib") + " --form triangular",
                 "--form must be");
}

TEST_F(Cli, LiveMappingOverUdp) {
  Prepare();
  ASSERT_EQ(MapLive("--model " + P("a.model"), "w2"), 0) << Slurp(P("live.err"));
  auto live = CsvTable::Load(P("live.csv"));
  ASSERT_TRUE(live.ok()) << live.message();
  EXPECT_EQ(live->row_count(), 300u);
  EXPECT_NE(Slurp(P("live.err")).find("malformed 0"), std::string::npos);
  // Live mapping equals offline mapping of the same samples (b neutral in both).
  auto rec = LoadRecording(P("w2/performance.csv"));
  ASSERT_TRUE(rec.ok());
  Recording strain_only = *rec;
  strain_only.lower.clear();
  strain_only.face.clear();
  ASSERT_TRUE(SaveRecording(P("w2/strain.csv"), strain_only).ok());
  ASSERT_EQ(Capture("map --model " + P("a.model") + " --recording " + P("w2/strain.csv") +
                    " --out " + P("offline.csv"))
                .exit_code,
            0);
  auto offline = CsvTable::Load(P("offline.csv"));
  ASSERT_TRUE(offline.ok());
  // Rows are matched by time: on a loaded machine loopback UDP may drop a datagram (the receiver
  // counts it as lost), so row numbers need not line up.
  std::map<long, std::size_t> offline_row;
  for (std::size_t r = 0; r < offline->row_count(); ++r) {
    offline_row[std::lround(*offline->Number(r, 0) * 100)] = r;
  }
  int compared = 0;
  for (std::size_t r = 0; r < live->row_count(); r += 7) {
    const auto it = offline_row.find(std::lround(*live->Number(r, 0) * 100));
    ASSERT_NE(it, offline_row.end()) << "live time " << *live->Number(r, 0);
    EXPECT_NEAR(*live->Number(r, 0), *offline->Number(it->second, 0), 1e-6);
    for (std::size_t c = 1; c < live->column_count(); ++c) {
      // The datagram carries ADC codes: the same quantised volts as the file, so the same weights.
      EXPECT_NEAR(*live->Number(r, c), *offline->Number(it->second, c), 1e-6) << r << "," << c;
    }
    ++compared;
  }
  EXPECT_GT(compared, 40);
}

// Live mapping with the lower face from a `t,b.<name>` track: each strain sample is mapped with the
// track's latest b. The trained T passes the camera's b through to x's lower channels, so x follows
// b; with b neutral it does not.
TEST_F(Cli, LiveMappingTakesTheLowerFaceFromATrack) {
  Prepare();
  // Wearing 2, calibrated, performs; its camera track is the b the live mapper is given. Streaming
  // simulates the same wearing again (deterministic), so strain and track are one performance.
  ASSERT_EQ(Capture("simulate --out " + P("w2") + " --wearing 2 --duration 5").exit_code, 0);
  Outcome calibrate = Capture("calibrate --model " + P("a.model") + " --recording " +
                              P("w2/sequence.csv") + " --out " + P("w2.calib"));
  ASSERT_EQ(calibrate.exit_code, 0) << calibrate.err;
  auto source = LoadRecording(P("w2/performance.csv"));
  ASSERT_TRUE(source.ok()) << source.message();
  ASSERT_TRUE(source->has_lower());
  std::vector<std::string> header{"t"};
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    header.push_back("b." + std::string(kChannels[c].name));
  }
  CsvWriter track(header);
  for (std::size_t r = 0; r < source->size(); ++r) {
    std::vector<double> row{source->time_s[r] - source->time_s[0]};
    for (int i = 0; i < kLowerChannelCount; ++i) {
      row.push_back(std::clamp(source->lower[r](i), 0.0, 1.0));
    }
    track.AddRow(row);
  }
  ASSERT_TRUE(track.Save(P("lower.csv")).ok());

  ASSERT_EQ(MapLive("--model " + P("a.model") + " --calibration " + P("w2.calib") +
                        " --lower-face " + P("lower.csv"),
                    "w2s"),
            0)
      << Slurp(P("live.err"));
  auto live = CsvTable::Load(P("live.csv"));
  ASSERT_TRUE(live.ok()) << live.message();
  ASSERT_GT(live->row_count(), 100u);
  auto b = LoadArkitCurves(P("lower.csv"));
  ASSERT_TRUE(b.ok()) << b.message();
  const int jaw = *ChannelIndex("jawOpen");
  const std::size_t jaw_column = *live->Column("x.jawOpen");
  const double t0 = *live->Number(0, 0);
  double error_with = 0, error_neutral = 0;
  ChannelWeights expected;
  for (std::size_t r = 0; r < live->row_count(); ++r) {
    b->Sample(*live->Number(r, 0) - t0, &expected);
    error_with += std::fabs(*live->Number(r, jaw_column) - expected[jaw]);
    error_neutral += std::fabs(0.0 - expected[jaw]);
  }
  error_with /= live->row_count();
  error_neutral /= live->row_count();
  std::printf(
      "x.jawOpen vs the track's b.jawOpen: %.4f with --lower-face, %.4f if b were ignored\n",
      error_with, error_neutral);
  EXPECT_LT(error_with, 0.05);
  EXPECT_GT(error_neutral, 0.1) << "the track must move the jaw for this test to mean anything";

  // Offline mapping of the same strain with the same track gives the same weights.
  auto rec = LoadRecording(P("w2/performance.csv"));
  ASSERT_TRUE(rec.ok());
  Recording strain_only = *rec;
  strain_only.lower.clear();
  strain_only.face.clear();
  ASSERT_TRUE(SaveRecording(P("w2/strain.csv"), strain_only).ok());
  ASSERT_EQ(
      Capture("map --model " + P("a.model") + " --calibration " + P("w2.calib") + " --recording " +
              P("w2/strain.csv") + " --lower-face " + P("lower.csv") + " --out " + P("offline.csv"))
          .exit_code,
      0);
  auto offline = CsvTable::Load(P("offline.csv"));
  ASSERT_TRUE(offline.ok());
  if (std::fabs(*offline->Number(0, 0) - t0) > 1e-9) {
    GTEST_SKIP() << "the first datagram was lost: the two runs' time origins differ";
  }
  for (std::size_t r = 0; r < live->row_count() && r < offline->row_count(); r += 11) {
    if (std::fabs(*live->Number(r, 0) - *offline->Number(r, 0)) > 1e-9) break;  // A later loss.
    EXPECT_NEAR(*live->Number(r, jaw_column), *offline->Number(r, jaw_column), 1e-6) << r;
  }
}

TEST_F(Cli, EvaluateWritesTablesAndPlots) {
  Outcome r = Capture("evaluate --out " + P("eval") +
                      " --train-seconds 40 --test-seconds 10 --wearings 1 --gp-points 300");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("wearing 1/1"), std::string::npos);  // Progress.
  for (const char* f :
       {"results.md", "rmse.csv", "fig11_modalities.png", "fig12_trace_browInnerUp.png",
        "fig12_rmse_per_channel.png", "fig13_error_distribution.png"}) {
    EXPECT_TRUE(fs::exists(dir_ / "eval" / f)) << f;
    EXPECT_GT(fs::file_size(dir_ / "eval" / f), 100u) << f;
  }
  EXPECT_EQ(Slurp(P("eval/results.md")).substr(0, 10), r.out.substr(0, 10));
  auto rmse = CsvTable::Load(P("eval/rmse.csv"));
  ASSERT_TRUE(rmse.ok()) << rmse.message();
  ASSERT_GE(rmse->row_count(), 5u);
  EXPECT_EQ(rmse->Cell(1, 0), "A model + A calibration");
  EXPECT_EQ(rmse->Cell(2, 0), "A model, no calibration");
  // browInnerUp: calibration helps.
  EXPECT_LT(*rmse->Number(1, 1), *rmse->Number(2, 1));
}

TEST_F(Cli, SimulatesRecordedCurves) {
  const char* assets = std::getenv("FACECAST_ASSETS_REF");
  if (!assets || !fs::exists(assets)) GTEST_SKIP() << "FACECAST_ASSETS_REF absent";
  const fs::path curves = fs::path(assets) / "curves/facecap/facecap_weights.csv";
  if (!fs::exists(curves)) GTEST_SKIP() << curves << " absent";
  Outcome r = Capture("simulate --out " + P("c") + " --curves " + curves.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto rec = LoadRecording(P("c/performance.csv"));
  ASSERT_TRUE(rec.ok()) << rec.message();
  EXPECT_TRUE(rec->has_face() && rec->has_lower());
  EXPECT_GT(rec->size(), 100u);
}

}  // namespace
}  // namespace facecast::capture::strain
