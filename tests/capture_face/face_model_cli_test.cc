// personalize's residual report and compare-rig through the real executable: --help, the figures a
// user reads, bad input named, the table written atomically to --out.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "capture_cli.h"
#include "facecast/shared/files.h"

namespace {

namespace fs = std::filesystem;
using facecast::capture::face::CliRun;
using facecast::capture::face::RunCapture;

class FaceModelCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* bin = std::getenv("FACECAST_BIN_DIR");
    if (bin == nullptr || !fs::exists(fs::path(bin) / "facecast-capture"))
      GTEST_SKIP() << "facecast-capture not built (FACECAST_BIN_DIR)";
    dir_ = fs::temp_directory_path() / ("facecast_face_model_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  CliRun Run(const std::string& args) { return RunCapture(dir_, args); }
  fs::path dir_;
};

TEST_F(FaceModelCli, PersonalizeReportsTheNeutralResidual) {
  const std::string neutral = (dir_ / "neutral").string(), model = (dir_ / "FACE.model").string();
  ASSERT_EQ(Run("render --out " + neutral + " --seed 41 --neutral --frames 4").code, 0);
  CliRun r = Run("personalize --sequence " + neutral + " --out " + model);
  ASSERT_EQ(r.code, 0) << r.err;
  double residual = -1, identity = -1, noise = -1;
  int vertices = 0;
  ASSERT_EQ(std::sscanf(r.out.c_str(),
                        "neutral residual %lf mm (identity fit %lf mm, refined over %d vertices; "
                        "the median depth's own noise %lf mm)",
                        &residual, &identity, &vertices, &noise),
            4)
      << r.out;
  EXPECT_LE(residual, identity);
  EXPECT_GT(vertices, 500);
  EXPECT_GT(noise, 0.1);
  EXPECT_LT(residual, 2.0 * noise);
  // The landmark vertices are checked against the committed lip regressor (0 re-picked on our own
  // faces, whose landmarks are where the regressor finds the lips).
  EXPECT_NE(r.err.find("landmark vertices re-picked"), std::string::npos) << r.err;
  r = Run("personalize --sequence " + neutral + " --out " + model + " --refine-rounds 0");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("refined over 0 vertices"), std::string::npos) << r.out;
  r = Run("personalize --sequence " + neutral + " --out " + model + " --refine-rounds 99");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("--refine-rounds"), std::string::npos) << r.err;
}

TEST_F(FaceModelCli, CompareRigHelpErrorsAndTable) {
  CliRun r = Run("compare-rig --help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--rig"), std::string::npos) << r.out;
  r = Run("compare-rig --rig " + (dir_ / "missing.glb").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("missing.glb"), std::string::npos) << r.err;
  // Our own avatar as the rig (a generated .glb with all 28 targets).
  ASSERT_EQ(Run("make-face --out " + dir_.string() + " --avatar r=7").code, 0);
  const std::string table = (dir_ / "table.txt").string();
  r = Run("compare-rig --rig " + (dir_ / "facecast_face_r.glb").string() + " --frames 3 --out " +
          table);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("jawOpen"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("mouthRollUpper"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("browInnerUp"), std::string::npos) << "only the 20 lower channels";
  EXPECT_EQ(*facecast::ReadFile(table), r.out);
}

}  // namespace
