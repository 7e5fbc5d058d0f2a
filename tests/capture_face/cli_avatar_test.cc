// render --avatar and track --face HEAD.glb through the real executable on a real scanned ARKit
// head (facecap, FACECAST_ASSETS_REF; skipped without it): the head is rendered as the headset sees
// it (upper face hidden, seated off nominal), its pose is written, and track takes the glb as the
// face model with the lip regressor on (landmarks found on the head's geometry, not refused),
// finds the seat and says how far off it is. make-vrm rigs the same head as VRM 0.x and 1.0.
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

namespace {

// make-vrm on the real scanned head: writes a VRM the reader takes as such (checked by reading the
// file's JSON chunk here), and refuses a bad version, a missing file and a head without a jaw
// target with a message naming what is wrong.
TEST(CaptureFaceAvatarCli, MakeVrmRigsAScannedHeadAndSaysWhatIsWrong) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  const fs::path head = fs::path(ref ? ref : "") / "gltf/facecap/facecap_head_generic_mit.glb";
  if (!fs::exists(fs::path(std::getenv("FACECAST_BIN_DIR")) / "facecast-capture"))
    GTEST_SKIP() << "facecast-capture not built";
  if (!fs::exists(head)) GTEST_SKIP() << "no reference head";
  const fs::path dir =
      fs::temp_directory_path() / ("facecast_make_vrm_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const char* version : {"0", "1"}) {
    const fs::path out = dir / (std::string("mit") + version + ".vrm");
    const CliRun ok = Capture(dir, "make-vrm --avatar " + head.string() + " --out " + out.string() +
                                       " --vrm " + version + " --perfect-sync");
    ASSERT_EQ(ok.code, 0) << ok.err;
    EXPECT_NE(ok.err.find("make-vrm: wrote " + out.string()), std::string::npos) << ok.err;
    const facecast::Result<std::string> bytes = facecast::ReadFile(out);
    ASSERT_TRUE(bytes.ok());
    ASSERT_EQ(bytes->substr(0, 4), "glTF");
    const std::string json = bytes->substr(20, 200000);
    EXPECT_NE(json.find(std::string(version) == "1" ? "\"VRMC_vrm\"" : "\"VRM\""),
              std::string::npos);
    EXPECT_NE(json.find(std::string(version) == "1" ? "\"jawOpen\"" : "\"JawOpen\""),
              std::string::npos)
        << "the perfect-sync expression";
  }
  const CliRun bad_version = Capture(dir, "make-vrm --avatar " + head.string() + " --out " +
                                              (dir / "x.vrm").string() + " --vrm 3");
  EXPECT_EQ(bad_version.code, 2);
  EXPECT_NE(bad_version.err.find("--vrm 3: expected 0 (VRM 0.x) or 1 (VRM 1.0)"), std::string::npos)
      << bad_version.err;
  const CliRun missing = Capture(dir, "make-vrm --avatar " + (dir / "none.glb").string() +
                                          " --out " + (dir / "x.vrm").string());
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.err.find("none.glb"), std::string::npos) << missing.err;
  const fs::path stress = fs::path(ref) / "gltf/khronos/MorphStressTest/MorphStressTest.glb";
  if (fs::exists(stress)) {  // Targets "Key 1".."Key 8": no jaw to find the chin by.
    const CliRun no_jaw =
        Capture(dir, "make-vrm --avatar " + stress.string() + " --out " + (dir / "x.vrm").string());
    EXPECT_EQ(no_jaw.code, 1);
    EXPECT_NE(no_jaw.err.find("no mesh with a jawOpen morph target"), std::string::npos)
        << no_jaw.err;
  }
  EXPECT_FALSE(fs::exists(dir / "x.vrm")) << "nothing is written on failure";
  fs::remove_all(dir);
}

}  // namespace
