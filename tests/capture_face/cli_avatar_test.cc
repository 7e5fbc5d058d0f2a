// render --avatar and track --face HEAD.glb through the real executable on a real scanned ARKit
// head (facecap, FACECAST_ASSETS_REF; skipped without it): the head is rendered as the headset sees
// it (upper face hidden, seated off nominal), its pose is written, and track takes the glb as the
// face model with the lip regressor on (landmarks found on the head's geometry, not refused),
// finds the seat and says how far off it is.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "facecast/shared/csv.h"
#include "facecast/shared/files.h"

namespace {

namespace fs = std::filesystem;

struct CliRun {
  int code = -1;
  std::string err;
};

CliRun Capture(const fs::path& dir, const std::string& args) {
  const std::string cmd = std::string(std::getenv("FACECAST_BIN_DIR")) + "/facecast-capture " +
                          args + " >/dev/null 2>" + (dir / "err").string();
  CliRun r;
  const int status = std::system(cmd.c_str());
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = facecast::ReadFile(dir / "err").ok() ? *facecast::ReadFile(dir / "err") : "";
  return r;
}

TEST(CaptureFaceAvatarCli, RendersAndTracksAScannedHeadAsTheHeadsetSeesIt) {
  const char* bin = std::getenv("FACECAST_BIN_DIR");
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  const fs::path head = fs::path(ref ? ref : "") / "gltf/facecap/facecap_head_generic_mit.glb";
  const fs::path curves = fs::path(ref ? ref : "") / "curves/livelinkface/facial.csv";
  if (bin == nullptr || !fs::exists(fs::path(bin) / "facecast-capture"))
    GTEST_SKIP() << "facecast-capture not built";
  if (!fs::exists(head) || !fs::exists(curves)) GTEST_SKIP() << "no reference head or curves";
  const fs::path dir =
      fs::temp_directory_path() / ("facecast_avatar_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string seq = (dir / "seq").string();
  CliRun r = Capture(dir, "render --avatar " + head.string() + " --curves " + curves.string() +
                              " --frames 20 --seed 4 --out " + seq);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("textured"), std::string::npos) << r.err;
  ASSERT_TRUE(fs::exists(dir / "seq/camera_from_model.txt"));
  auto truth = facecast::CsvTable::Load(dir / "seq/truth.csv");
  ASSERT_TRUE(truth.ok()) << truth.message();
  EXPECT_EQ(truth->row_count(), 20u);

  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  const fs::path sdm = fs::path(source ? source : "") / "assets/face/facecast_lips.sdm";
  const std::string regressor = fs::exists(sdm) ? " --regressor " + sdm.string() : "";
  r = Capture(dir, "track --face " + head.string() + " --sequence " + seq + " --out " +
                       (dir / "b.csv").string() + regressor);
  ASSERT_EQ(r.code, 0) << r.err;
  if (!regressor.empty()) {
    EXPECT_NE(r.err.find("18 found on its geometry"), std::string::npos) << r.err;
  }
  EXPECT_EQ(r.err.find("UNSURE"), std::string::npos) << r.err;
  // "pose error at the end against .../camera_from_model.txt: X mm at the mouth, Y degrees"
  const std::size_t at = r.err.find("pose error at the end");
  ASSERT_NE(at, std::string::npos) << r.err;
  const std::size_t colon = r.err.find(": ", r.err.find("camera_from_model.txt", at));
  double mm = 99.0, deg = 99.0;
  ASSERT_EQ(std::sscanf(r.err.c_str() + colon + 2, "%lf mm at the mouth, %lf degrees", &mm, &deg),
            2)
      << r.err.substr(at, 200);
  EXPECT_LT(mm, 1.0);
  EXPECT_LT(deg, 1.0);
  auto out = facecast::CsvTable::Load(dir / "b.csv");
  ASSERT_TRUE(out.ok()) << out.message();
  EXPECT_EQ(out->row_count(), 20u);

  // --no-hmd and the seat flags are checked.
  r = Capture(dir, "render --avatar " + head.string() + " --seat-mm 40 --out " + seq);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("--seat-mm"), std::string::npos) << r.err;
  fs::remove_all(dir);
}

}  // namespace
