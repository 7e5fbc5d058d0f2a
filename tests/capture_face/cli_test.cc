// The subcommands end to end through the real executable: render -> personalize -> track, with a
// corrupt frame in the sequence (reported and skipped, not fatal), --help, and bad flags.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "capture_cli.h"
#include "facecast/shared/csv.h"
#include "facecast/shared/files.h"

namespace {

namespace fs = std::filesystem;
using facecast::capture::face::CliRun;
using facecast::capture::face::RunCapture;

CliRun Capture(const std::string& args) {
  const fs::path dir = fs::temp_directory_path() / ("facecast_cli_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return RunCapture(dir, args);
}

class CaptureFaceCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (std::getenv("FACECAST_BIN_DIR") == nullptr ||
        !fs::exists(fs::path(std::getenv("FACECAST_BIN_DIR")) / "facecast-capture")) {
      GTEST_SKIP() << "facecast-capture not built (FACECAST_BIN_DIR)";
    }
    dir_ = fs::temp_directory_path() / ("facecast_cli_data_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(CaptureFaceCli, EveryCommandHasHelp) {
  for (const char* command : {"make-face", "render", "personalize", "track", "train-lips"}) {
    const CliRun r = Capture(std::string(command) + " --help");
    EXPECT_EQ(r.code, 0) << command;
    EXPECT_NE(r.out.find("--"), std::string::npos) << command;
  }
  // Live capture says which depth backends this OpenCV has (Debian's has none).
  const CliRun live = Capture("track --face /nonexistent.model --live 0 --out /tmp/x.csv");
  EXPECT_NE(live.code, 0);
  const CliRun usage = Capture("track --out /tmp/x.csv");
  EXPECT_EQ(usage.code, 2) << usage.err;
  const CliRun bad =
      Capture("track --face /nonexistent.model --sequence /nonexistent --out /tmp/x.csv");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.err.find("/nonexistent"), std::string::npos) << bad.err;
}

TEST_F(CaptureFaceCli, RenderPersonalizeTrackWithACorruptFrame) {
  const std::string neutral = (dir_ / "neutral").string(), seq = (dir_ / "seq").string();
  const std::string model = (dir_ / "FACE.model").string(), out = (dir_ / "B.csv").string();
  ASSERT_EQ(Capture("render --out " + neutral + " --seed 77 --neutral --frames 4").code, 0);
  CliRun r = Capture("personalize --sequence " + neutral + " --out " + model);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("fitness"), std::string::npos);
  // With a lip regressor (the landmarks re-picked) b0's lip line was refined with it too.
  EXPECT_EQ(r.err.find("personalize: lip line: lips found in") != std::string::npos,
            r.err.find("landmark vertices re-picked") != std::string::npos)
      << r.err;
  r = Capture("render --out " + seq + " --seed 77 --frames 12");
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_TRUE(facecast::WriteFileAtomically(dir_ / "seq/depth/000005.png", "garbage").ok());
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  std::string regressor;
  if (source && fs::exists(fs::path(source) / "assets/face/facecast_lips.sdm")) {
    regressor = " --regressor " + (fs::path(source) / "assets/face/facecast_lips.sdm").string();
  }
  r = Capture("track --face " + model + " --sequence " + seq + " --out " + out + regressor);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("frame 5 skipped"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("000005.png"), std::string::npos) << r.err;
  auto table = facecast::CsvTable::Load(out);
  ASSERT_TRUE(table.ok()) << table.message();
  EXPECT_EQ(table->row_count(), 11u);
  EXPECT_TRUE(table->Column("t").has_value());
  EXPECT_TRUE(table->Column("b.jawOpen").has_value());
  EXPECT_TRUE(table->Column("b.mouthRollUpper").has_value());
  EXPECT_FALSE(table->Column("b.browInnerUp").has_value())
      << "only the 20 lower-face channels are tracked";
  auto truth = facecast::CsvTable::Load(dir_ / "seq/truth.csv");
  ASSERT_TRUE(truth.ok());
  EXPECT_EQ(truth->column_count(), 29u);
}

TEST_F(CaptureFaceCli, RenderTakesArkitCurves) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  const fs::path curves = fs::path(ref ? ref : "") / "curves/livelinkface/facial.csv";
  if (!fs::exists(curves)) GTEST_SKIP() << "no reference curves";
  const CliRun r = Capture("render --out " + (dir_ / "curves").string() + " --curves " +
                           curves.string() + " --frames 5");
  ASSERT_EQ(r.code, 0) << r.err;
  auto truth = facecast::CsvTable::Load(dir_ / "curves/truth.csv");
  ASSERT_TRUE(truth.ok());
  EXPECT_EQ(truth->row_count(), 5u);
}

// train-lips with heads: a head that is not there or not a glTF is named with the reason; with the
// facecap heads (FACECAST_ASSETS_REF) a tiny training with one of them and a report on the other.
TEST_F(CaptureFaceCli, TrainLipsWithHeads) {
  const std::string out = (dir_ / "lips.sdm").string();
  CliRun r = Capture("train-lips --out " + out + " --head /nonexistent/head.glb");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("/nonexistent/head.glb"), std::string::npos) << r.err;
  const fs::path garbage = dir_ / "garbage.glb";
  ASSERT_TRUE(facecast::WriteFileAtomically(garbage, "not a glb").ok());
  r = Capture("train-lips --out " + out + " --test-head " + garbage.string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("garbage.glb"), std::string::npos) << r.err;
  r = Capture("train-lips --images 20");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--out"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));

  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  const fs::path heads = fs::path(ref != nullptr ? ref : "") / "gltf/facecap";
  if (ref == nullptr || !fs::exists(heads / "facecap_head_generic_mit.glb"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF/gltf/facecap not found";
  r = Capture("train-lips --out " + out + " --images 12 --held-out 2 --head " +
              (heads / "facecap_head_generic_mit.glb").string() + " --head-images 6 --test-head " +
              (heads / "facecap_plain.glb").string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("6 training images of facecap_head_generic_mit.glb"), std::string::npos)
      << r.err;
  EXPECT_NE(r.out.find("trained      facecap_plain.glb "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("trained      facecap_plain.glb varied"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(out));
  // Evaluation only: the regressor just written as the baseline, nothing trained.
  const fs::path sheet = dir_ / "sheet.png";
  r = Capture("train-lips --baseline " + out + " --held-out 2 --plot " + sheet.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("lips         own appearance"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("trained"), std::string::npos) << r.out;
  facecast::Result<std::string> png = facecast::ReadFile(sheet);
  ASSERT_TRUE(png.ok()) << png.message();
  EXPECT_EQ(png->substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
}

// Example-based rigging through the command line: `render --examples` writes the prompted
// examples and prompts.csv, `personalize --examples` refines the model with them (and says what it
// did); a prompts.csv naming no channel is refused with the file and the column.
TEST_F(CaptureFaceCli, RenderExamplesAndPersonalizeWithThem) {
  const std::string neutral = (dir_ / "neutral").string(), examples = (dir_ / "ex").string();
  ASSERT_EQ(Capture("render --out " + neutral + " --seed 77 --neutral --frames 3").code, 0);
  CliRun r = Capture("render --out " + examples + " --seed 78 --examples --frames-per-example 1");
  ASSERT_EQ(r.code, 0) << r.err;
  auto prompts = facecast::CsvTable::Load(dir_ / "ex/prompts.csv");
  ASSERT_TRUE(prompts.ok()) << prompts.message();
  EXPECT_EQ(prompts->row_count(), 27u);  // Neutral, the 20 lower channels, 6 combinations.
  auto truth = facecast::CsvTable::Load(dir_ / "ex/truth.csv");
  ASSERT_TRUE(truth.ok()) << truth.message();
  EXPECT_EQ(truth->row_count(), 54u);  // Each hold after its rest, one frame each.
  ASSERT_TRUE(prompts->Column("rest_first").has_value());
  EXPECT_EQ(prompts->Cell(1, *prompts->Column("rest_first")), "2");
  EXPECT_EQ(prompts->Cell(1, *prompts->Column("first_frame")), "3");
  r = Capture("personalize --sequence " + neutral + " --out " + (dir_ / "FACE.model").string() +
              " --keep-landmarks --examples " + examples + " --rig-iterations 1 --rig-plot " +
              (dir_ / "rig.png").string());
  ASSERT_EQ(r.code, 0) << r.err;
  const cv::Mat plot = cv::imread((dir_ / "rig.png").string());
  EXPECT_EQ(plot.cols, 640);
  EXPECT_EQ(plot.rows, 400);
  EXPECT_NE(r.out.find("examples' residual"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("27 enrolment examples"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("neutral (--sequence)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("jawOpen 1.00->"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(dir_ / "FACE.model"));

  ASSERT_TRUE(facecast::WriteFileAtomically(dir_ / "ex/prompts.csv",
                                            "first_frame,last_frame,name,b.jawOpne\n0,0,x,1\n")
                  .ok());
  r = Capture("personalize --sequence " + neutral + " --out " + (dir_ / "F2.model").string() +
              " --keep-landmarks --examples " + examples);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("prompts.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("b.jawOpne"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "F2.model"));
  // A rest's first frame without its last.
  ASSERT_TRUE(facecast::WriteFileAtomically(dir_ / "ex/prompts.csv",
                                            "first_frame,last_frame,name,b.jawOpen,rest_first\n"
                                            "1,1,x,1,0\n")
                  .ok());
  r = Capture("personalize --sequence " + neutral + " --out " + (dir_ / "F3.model").string() +
              " --keep-landmarks --examples " + examples);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("rest_last"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "F3.model"));
}

}  // namespace
