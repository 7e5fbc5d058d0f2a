// facecast-viewer as scripts use it: the CLI contract, headless screenshots under a private Xvfb,
// playback and pinned channels changing what is drawn, and clear errors for bad files and flags.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "facecast/viewer/screenshot.h"
#include "test_gltf.h"
#include "xvfb.h"

namespace facecast::viewer {
namespace {

struct Outcome {
  int exit_code = -1;
  std::string output;  // stdout and stderr.
};

std::string Viewer() {
  const char* bin = std::getenv("FACECAST_BIN_DIR");
  return std::string(bin ? bin : ".") + "/facecast-viewer";
}
std::filesystem::path SourceDir() {
  const char* env = std::getenv("FACECAST_SOURCE_DIR");
  return env ? std::filesystem::path(env) : std::filesystem::path(".");
}

Outcome Execute(const std::string& arguments) {
  Outcome run;
  FILE* pipe = ::popen((Viewer() + " " + arguments + " 2>&1").c_str(), "r");
  if (!pipe) return run;
  std::array<char, 4096> buffer;
  while (std::size_t n = std::fread(buffer.data(), 1, buffer.size(), pipe))
    run.output.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

class ViewerCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::string why;
    xvfb_ = testing::Xvfb::Start(&why).release();
    if (!xvfb_) error_ = new std::string(why);
  }
  static void TearDownTestSuite() {
    delete xvfb_;
    xvfb_ = nullptr;
  }
  void SetUp() override { ASSERT_TRUE(error_ == nullptr) << *error_; }
  static std::filesystem::path Temp(const std::string& name) {
    const auto dir =
        std::filesystem::temp_directory_path() / ("facecast_cli_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return dir / name;
  }
  static testing::Xvfb* xvfb_;
  static std::string* error_;
};
testing::Xvfb* ViewerCli::xvfb_ = nullptr;
std::string* ViewerCli::error_ = nullptr;

std::size_t DiffPixels(const RgbImage& a, const RgbImage& b) {
  std::size_t n = 0;
  for (std::size_t i = 0; i + 2 < a.rgb.size() && i + 2 < b.rgb.size(); i += 3) {
    n += std::abs(a.rgb[i] - b.rgb[i]) + std::abs(a.rgb[i + 1] - b.rgb[i + 1]) +
             std::abs(a.rgb[i + 2] - b.rgb[i + 2]) >
         24;
  }
  return n;
}

TEST_F(ViewerCli, HelpShowsTheContract) {
  const Outcome run = Execute("--help");
  EXPECT_EQ(run.exit_code, 0);
  for (const char* flag : {"--server", "--token", "--avatar", "--map", "--play", "--set", "--size",
                           "--frames", "--screenshot", "--contact-sheet"}) {
    EXPECT_NE(run.output.find(flag), std::string::npos) << flag << "\n" << run.output;
  }
}

TEST_F(ViewerCli, ScreenshotOfTheDefaultAvatarsShowsTwoFacesAndPinnedJawMovesPixels) {
  if (!std::filesystem::exists(SourceDir() / "assets/face/facecast_face_a.glb"))
    GTEST_SKIP() << "project avatars absent";
  const auto closed = Temp("closed.png");
  const auto open = Temp("open.png");
  const Outcome a = Execute("--size 640x360 --frames 2 --msaa 0 --screenshot " + closed.string());
  ASSERT_EQ(a.exit_code, 0) << a.output;
  // The face's 28 channel targets and the parts' (eyes, lids, brows, teeth, tongue, hair); the
  // lids' eyeWide/eyeSquint wait for a mapping, nothing in the 28 channels drives them.
  EXPECT_NE(a.output.find("facecast_face_a.glb: 64 of 68 morph targets driven"), std::string::npos)
      << a.output;
  const Outcome b =
      Execute("--size 640x360 --frames 2 --msaa 0 --set jawOpen=1 --screenshot " + open.string());
  ASSERT_EQ(b.exit_code, 0) << b.output;
  Result<RgbImage> ia = ReadPng(closed);
  Result<RgbImage> ib = ReadPng(open);
  ASSERT_TRUE(ia.ok() && ib.ok());
  EXPECT_EQ(ia->width, 640);
  EXPECT_EQ(ia->height, 360);
  // Something is drawn in each half (two avatars side by side): pixels unlike the background.
  const std::uint8_t* background = ia->At(0, 0);
  for (int half = 0; half < 2; ++half) {
    std::size_t lit = 0;
    for (int y = 0; y < ia->height; ++y) {
      for (int x = half * 320; x < half * 320 + 320; ++x) {
        const std::uint8_t* p = ia->At(x, y);
        lit += std::abs(p[0] - background[0]) + std::abs(p[1] - background[1]) +
                   std::abs(p[2] - background[2]) >
               24;
      }
    }
    EXPECT_GT(lit, 5000u) << "half " << half;
  }
  EXPECT_GT(DiffPixels(*ia, *ib), 300u);
  // Written atomically: no temporary file left beside it.
  for (const auto& entry : std::filesystem::directory_iterator(closed.parent_path())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
  }
}

// The user's path for VRM: make-face writes VRM 0.x and 1.0 copies of avatar a, the viewer loads
// both, reports them, and the jaw moves their pixels.
TEST_F(ViewerCli, ShowsTheVrmFilesMakeFaceWrites) {
  const std::filesystem::path dir = Temp("vrm_out");
  const char* bin = std::getenv("FACECAST_BIN_DIR");
  const std::string capture = std::string(bin ? bin : ".") + "/facecast-capture";
  const std::string make =
      capture + " make-face --out " + dir.string() + " --avatar a=1 --vrm 0 --vrm 1 2>&1";
  ASSERT_EQ(std::system(make.c_str()), 0) << make;
  const std::string avatars = "--avatar " + (dir / "facecast_face_a_vrm1.vrm").string() + " " +
                              (dir / "facecast_face_a_vrm0.vrm").string();
  const auto closed = Temp("vrm_closed.png");
  const auto open = Temp("vrm_open.png");
  const Outcome a = Execute(avatars + " --size 640x360 --frames 2 --msaa 0 --head 20,0,0 " +
                            "--screenshot " + closed.string());
  ASSERT_EQ(a.exit_code, 0) << a.output;
  for (const char* line :
       {"VRMC_vrm: used, VRM 1.0: 11 expressions (11 preset, 0 custom)",
        "VRMC_materials_mtoon: approximated", "VRM: used, VRM 0.x: 11 expressions (11 preset",
        "VRM 1.0: 10 of 11 expressions driven", "VRM 0.x: 10 of 11 expressions driven",
        "the head pose turns its neck and head"}) {
    EXPECT_NE(a.output.find(line), std::string::npos) << line << "\n" << a.output;
  }
  const Outcome b = Execute(avatars + " --size 640x360 --frames 2 --msaa 0 --head 20,0,0 " +
                            "--set jawOpen=1 --screenshot " + open.string());
  ASSERT_EQ(b.exit_code, 0) << b.output;
  Result<RgbImage> ia = ReadPng(closed);
  Result<RgbImage> ib = ReadPng(open);
  ASSERT_TRUE(ia.ok() && ib.ok());
  EXPECT_GT(DiffPixels(*ia, *ib), 300u);
}

// --contact-sheet: 29 tiles (neutral, then each channel at weight 1) in a 6-column grid; every
// channel's tile differs from the neutral one, and only in the face's middle (not in the labels'
// band at the bottom, whose text differs).
TEST_F(ViewerCli, ContactSheetHasATileForEveryChannelThatDiffersFromNeutral) {
  if (!std::filesystem::exists(SourceDir() / "assets/face/facecast_face_a.glb"))
    GTEST_SKIP() << "project avatars absent";
  const auto sheet = Temp("sheet.png");
  constexpr int kTile = 96;
  const Outcome run = Execute("--contact-sheet " + sheet.string() + " --tile " +
                              std::to_string(kTile) + " --msaa 0");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  Result<RgbImage> image = ReadPng(sheet);
  ASSERT_TRUE(image.ok()) << image.message();
  ASSERT_EQ(image->width, 6 * kTile);
  ASSERT_EQ(image->height, 5 * kTile);
  auto tile_difference = [&](int t) {
    const int x0 = (t % 6) * kTile, y0 = (t / 6) * kTile;
    std::size_t n = 0;
    for (int y = 0; y < kTile * 8 / 10; ++y) {  // Above the label.
      for (int x = 0; x < kTile; ++x) {
        const std::uint8_t* p = image->At(x, y);
        const std::uint8_t* q = image->At(x0 + x, y0 + y);
        n += std::abs(p[0] - q[0]) + std::abs(p[1] - q[1]) + std::abs(p[2] - q[2]) > 24;
      }
    }
    return n;
  };
  std::size_t lit = 0;
  for (int y = 0; y < kTile; ++y) {
    for (int x = 0; x < kTile; ++x) lit += image->At(x, y)[0] > 80;
  }
  EXPECT_GT(lit, static_cast<std::size_t>(kTile * kTile / 5)) << "the neutral tile shows a face";
  for (int c = 0; c < 28; ++c) {
    EXPECT_GT(tile_difference(c + 1), 3u) << "channel " << c << " tile looks like neutral";
  }
  // The unused 30th slot is background, as the neutral tile's corner.
  const std::uint8_t* corner = image->At(5 * kTile + kTile / 2, 4 * kTile + kTile / 2);
  const std::uint8_t* neutral_corner = image->At(1, 1);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(corner[c], neutral_corner[c], 3);
  EXPECT_NE(run.output.find("neutral and at each of the 28 channels"), std::string::npos)
      << run.output;
  // It is one avatar's: two are refused with a reason.
  const Outcome two =
      Execute("--contact-sheet " + sheet.string() + " --avatar a.glb --avatar b.glb");
  EXPECT_EQ(two.exit_code, 1) << two.output;
  EXPECT_NE(two.output.find("at most one --avatar"), std::string::npos) << two.output;
}

TEST_F(ViewerCli, PlaysACoefficientCsv) {
  const auto plane = testing::WriteTemp("cli_plane.glb", testing::FacePlane::Build().ToGlb());
  const auto csv = Temp("coeffs.csv");
  std::ofstream(csv) << "t,x.jawOpen,x.browInnerUp\n0.0,0.0,0.0\n1.0,1.0,0.5\n2.0,0.0,0.0\n";
  const auto at0 = Temp("t0.png");
  const auto at1 = Temp("t1.png");
  const auto at1_again = Temp("t1b.png");
  const std::string common =
      "--avatar " + plane.string() + " --play " + csv.string() + " --size 320x240 --msaa 0";
  ASSERT_EQ(Execute(common + " --frames 1 --screenshot " + at0.string()).exit_code, 0);
  // 61 frames at 60 fps: t = 1 s, jawOpen = 1.
  const Outcome r = Execute(common + " --frames 61 --screenshot " + at1.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ASSERT_EQ(
      Execute(common + " --frames 1 --start 1.0 --screenshot " + at1_again.string()).exit_code, 0);
  Result<RgbImage> a = ReadPng(at0), b = ReadPng(at1), c = ReadPng(at1_again);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_GT(DiffPixels(*a, *b), 200u);
  EXPECT_LT(DiffPixels(*b, *c), 20u) << "the fixed clock makes headless runs repeatable";
}

TEST_F(ViewerCli, MalformedAvatarNamesTheFileAndProblem) {
  const auto truncated =
      testing::WriteTemp("cli_truncated.glb", testing::FacePlane::Build().ToGlb().substr(0, 100));
  Outcome run = Execute("--avatar " + truncated.string() + " --frames 1");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.output.find(truncated.string()), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("truncated"), std::string::npos) << run.output;

  // A required extension the reader lacks is refused by name (meshopt is read now, and the load
  // report in the log says so).
  testing::GltfBuilder b = testing::FacePlane::Build();
  b.doc()["extensionsRequired"] = {"EXT_mesh_gpu_instancing"};
  b.doc()["extensionsUsed"] = {"EXT_mesh_gpu_instancing"};
  const auto instanced = testing::WriteTemp("cli_instanced.glb", b.ToGlb());
  run = Execute("--avatar " + instanced.string() + " --frames 1");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.output.find("cli_instanced.glb"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("EXT_mesh_gpu_instancing"), std::string::npos) << run.output;
  b.doc()["extensionsRequired"] = {"EXT_meshopt_compression"};
  b.doc()["extensionsUsed"] = {"EXT_meshopt_compression", "KHR_lights_punctual"};
  const auto meshopt = testing::WriteTemp("cli_meshopt.glb", b.ToGlb());
  run = Execute("--avatar " + meshopt.string() + " --frames 1");
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("EXT_meshopt_compression (required): used"), std::string::npos)
      << run.output;
  EXPECT_NE(run.output.find("KHR_lights_punctual: ignored"), std::string::npos) << run.output;

  run = Execute("--avatar /nonexistent/x.glb --frames 1");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.output.find("/nonexistent/x.glb"), std::string::npos) << run.output;
}

TEST_F(ViewerCli, BadFlagsAndFilesAreRefusedClearly) {
  const auto plane = testing::WriteTemp("cli_plane2.glb", testing::FacePlane::Build().ToGlb());
  const std::string avatar = "--avatar " + plane.string();
  struct Case {
    std::string arguments;
    int exit_code;
    std::string expect;
  };
  const auto bad_map = Temp("bad_map.json");
  std::ofstream(bad_map) << "{\"targets\": {\"jawOpen\": {\"from\": {\"noSuchChannel\": 1}}}}";
  const auto bad_csv = Temp("bad.csv");
  std::ofstream(bad_csv) << "t,x.jawOpen\n0,0.1\n0.5,oops\n";
  for (const Case& c :
       {Case{avatar + " --set jawOpne=1", 1, "'jawOpne' is not a channel"},
        Case{avatar + " --set jawOpen=x", 1, "expected a number"},
        Case{avatar + " --size 12by3", 1, "--size"}, Case{avatar + " --morph fpga", 1, "--morph"},
        Case{avatar + " --map " + bad_map.string(), 1, "bad_map.json: target 'jawOpen'"},
        Case{avatar + " --play " + bad_csv.string(), 1, "bad.csv:3"},
        Case{avatar + " --server 127.0.0.1:1", 2, "--server and --token go together"},
        Case{avatar + " --frames", 2, "--frames needs a value"}}) {
    const Outcome run = Execute(c.arguments);
    EXPECT_EQ(run.exit_code, c.exit_code) << c.arguments << "\n" << run.output;
    EXPECT_NE(run.output.find(c.expect), std::string::npos) << c.arguments << "\n" << run.output;
  }
}

TEST_F(ViewerCli, MappingFileDrivesAnAvatarWithOtherTargetNames) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  if (!ref || !std::filesystem::exists(std::filesystem::path(ref) / "gltf"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF absent";
  const std::string model =
      (std::filesystem::path(ref) / "gltf/khronos/MorphStressTest/MorphStressTest.glb").string();
  const std::string map = (SourceDir() / "client/viewer/maps/example.json").string();
  const auto a = Temp("stress0.png");
  const auto b = Temp("stress1.png");
  const Outcome without = Execute(
      "--avatar " + model + " --size 320x240 --msaa 0 --set jawOpen=1 --screenshot " + a.string());
  ASSERT_EQ(without.exit_code, 0) << without.output;
  EXPECT_NE(without.output.find("0 of 8 morph targets driven"), std::string::npos)
      << without.output;
  const Outcome with =
      Execute("--avatar " + model + " --map " + map +
              " --size 320x240 --msaa 0 --set jawOpen=1 --screenshot " + b.string());
  ASSERT_EQ(with.exit_code, 0) << with.output;
  EXPECT_NE(with.output.find("8 of 8 morph targets driven"), std::string::npos) << with.output;
  Result<RgbImage> ia = ReadPng(a), ib = ReadPng(b);
  ASSERT_TRUE(ia.ok() && ib.ok());
  EXPECT_GT(DiffPixels(*ia, *ib), 50u) << "Key 1 follows jawOpen through the map";
}

}  // namespace
}  // namespace facecast::viewer
