// `facecast-capture enrol` rigs FACE.model from the holds it saw, and `--record` lets `personalize
// --examples` redo the same offline: real processes on loopback, the simulated person (our own
// avatar 7 in front of the outside camera: the project's own face, not a real person). Labelled
// slow: the enrolment's 26 s in real time, two rigging runs and two personalisations (about 40 s
// of CPU, over a minute on this loaded machine).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "enrol_cli_fixture.h"
#include "facecast/capture/face/personalize.h"
#include "facecast/shared/csv.h"

namespace facecast::capture::live {
namespace {

namespace fs = std::filesystem;
using cli_testing::Slurp;
using enrol_testing::EnrolCli;
using enrol_testing::kTiming;

// The lower face's RMSE of `track`'s output against `render`'s truth.csv, row for row (the same
// frame times), over the 20 lower channels.
double LowerRmse(const fs::path& estimate, const fs::path& truth) {
  auto e = CsvTable::Load(estimate);
  auto t = CsvTable::Load(truth);
  EXPECT_TRUE(e.ok()) << e.message();
  EXPECT_TRUE(t.ok()) << t.message();
  if (!e.ok() || !t.ok()) return 1e9;
  EXPECT_EQ(e->row_count(), t->row_count());
  double sq = 0;
  int n = 0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    const std::string name = "b." + std::string(kChannels[c].name);
    const auto ec = e->Column(name), tc = t->Column(name);
    EXPECT_TRUE(ec && tc) << name;
    if (!ec || !tc) return 1e9;
    for (std::size_t r = 0; r < std::min(e->row_count(), t->row_count()); ++r) {
      auto a = e->Number(r, *ec), b = t->Number(r, *tc);
      if (!a.ok() || !b.ok()) return 1e9;
      sq += (*a - *b) * (*a - *b);
      ++n;
    }
  }
  return std::sqrt(sq / std::max(n, 1));
}

// The largest difference of two face models' b0 and B, metres.
double ModelDifference(const face::FaceModel& a, const face::FaceModel& b) {
  EXPECT_EQ(a.neutral.vertex_count(), b.neutral.vertex_count());
  if (a.neutral.vertex_count() != b.neutral.vertex_count()) return 1e9;
  double most = 0;
  for (int v = 0; v < a.neutral.vertex_count(); ++v) {
    most = std::max<double>(most, (a.neutral.positions[v] - b.neutral.positions[v]).norm());
    for (int c = 0; c < kChannelCount; ++c) {
      if (!a.has_expression[c] || !b.has_expression[c]) continue;
      most = std::max<double>(most, (a.expressions[c][v] - b.expressions[c][v]).norm());
    }
  }
  return most;
}

// enrol rigs FACE.model from the holds it saw (the outside camera, our own avatar 7: the project's
// own face, not a real person); `--record` keeps the frames and the holds' prompts, from which
// `personalize --examples` redoes the same personalisation and rigging offline (the command is in
// the report); and the rigged face tracks a held-out performance through the headset no worse
// than the unrigged one (the same personalisation without --examples).
TEST_F(EnrolCli, HoldsRigTheFaceAndPersonalizeRedoesItFromTheRecording) {
  ASSERT_EQ(Enrol(std::string("--out me --quiet --record rec") + kTiming,
                  std::string("--enrolment --ramp 0.25") + kTiming),
            0)
      << Slurp(dir_ / "enrol.err");
  EXPECT_TRUE(fs::exists(dir_ / "me/rig_residual.png"));
  const std::string report = Slurp(dir_ / "me/report.txt");
  EXPECT_NE(report.find("example rigging: "), std::string::npos) << report;
  EXPECT_NE(report.find("rigged; per alternation (mm):"), std::string::npos) << report;
  // prompts.csv: one row per hold that had frames, in the script's order, on the recording's frame
  // numbers, each with its rest (the countdown's frames before it).
  auto prompts = CsvTable::Load(dir_ / "rec/rgbd/prompts.csv");
  ASSERT_TRUE(prompts.ok()) << prompts.message();
  EXPECT_GE(prompts->row_count(), 18u);
  EXPECT_EQ(prompts->column_count(), 5u + kChannelCount);
  const auto first = prompts->Column("first_frame"), last = prompts->Column("last_frame"),
             name = prompts->Column("name"), rest_first = prompts->Column("rest_first"),
             rest_last = prompts->Column("rest_last");
  ASSERT_TRUE(first && last && name && rest_first && rest_last);
  double previous = -1;
  for (std::size_t r = 0; r < prompts->row_count(); ++r) {
    const double a = *prompts->Number(r, *first), b = *prompts->Number(r, *last);
    const double ra = *prompts->Number(r, *rest_first), rb = *prompts->Number(r, *rest_last);
    EXPECT_GT(ra, previous) << r;
    EXPECT_LE(ra, rb) << r;
    EXPECT_LT(rb, a) << r;
    EXPECT_LE(a, b);
    previous = b;
  }
  EXPECT_EQ(prompts->Cell(0, *name), "neutral");
  EXPECT_EQ(prompts->Cell(prompts->row_count() - 1, *name), "lips in");

  // The offline command the report gives, as given.
  const std::string marker = "facecast-capture personalize ";
  const std::size_t at = report.find(marker);
  ASSERT_NE(at, std::string::npos) << report;
  std::string offline = report.substr(at + marker.size());
  offline = offline.substr(0, offline.find('\n'));
  const std::string out_flag = "--out FACE.model";
  ASSERT_NE(offline.find(out_flag), std::string::npos) << offline;
  offline.replace(offline.find(out_flag), out_flag.size(), "--out offline.model");
  ASSERT_EQ(Sh(Capture("personalize " + offline + " >offline.out 2>offline.err")), 0)
      << Slurp(dir_ / "offline.err");
  std::string unrigged = offline;
  unrigged.replace(unrigged.find("--examples rec/rgbd"), 19, "");
  unrigged.replace(unrigged.find("offline.model"), 13, "unrigged.model");
  ASSERT_EQ(Sh(Capture("personalize " + unrigged + " >unrigged.out 2>unrigged.err")), 0)
      << Slurp(dir_ / "unrigged.err");
  auto live_face = face::LoadPersonalFace(dir_ / "me/FACE.model");
  auto offline_face = face::LoadPersonalFace(dir_ / "offline.model");
  auto unrigged_face = face::LoadPersonalFace(dir_ / "unrigged.model");
  ASSERT_TRUE(live_face.ok() && offline_face.ok() && unrigged_face.ok());
  const double agree = ModelDifference(live_face->model, offline_face->model);
  const double rigging = ModelDifference(live_face->model, unrigged_face->model);
  std::printf(
      "enrol's rigged FACE.model against personalize offline: %.2g m apart; against the "
      "unrigged one %.2g m\n",
      agree, rigging);
  EXPECT_LT(agree, 1e-6) << "the offline redo differs from enrol's";
  EXPECT_GT(rigging, 1e-4) << "the rigging changed nothing";
  EXPECT_TRUE(live_face->camera_from_model.isApprox(unrigged_face->camera_from_model, 1e-5f));

  // A held-out performance of the same person through the headset (`render --seed 7`: avatar 7,
  // its random performance), tracked with both.
  ASSERT_EQ(Sh(Capture("render --seed 7 --frames 150 --out held >/dev/null 2>&1")), 0);
  ASSERT_EQ(Sh(Capture("track --face me/FACE.model --sequence held --out rigged.csv >/dev/null "
                       "2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("track --face unrigged.model --sequence held --out unrigged.csv "
                       ">/dev/null 2>&1")),
            0);
  const double rigged_rmse = LowerRmse(dir_ / "rigged.csv", dir_ / "held/truth.csv");
  const double unrigged_rmse = LowerRmse(dir_ / "unrigged.csv", dir_ / "held/truth.csv");
  std::printf(
      "held-out performance (avatar 7, 150 frames through the headset): lower-face RMSE "
      "%.4f unrigged, %.4f rigged\n",
      unrigged_rmse, rigged_rmse);
  EXPECT_LT(rigged_rmse, unrigged_rmse + 0.01);
}

}  // namespace
}  // namespace facecast::capture::live
