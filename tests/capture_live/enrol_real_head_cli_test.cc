// The live synthetic camera on a real scanned ARKit head we did not make (Face Cap,
// FACECAST_ASSETS_REF; every test skips cleanly without it): `--rgbd
// synthetic:HEAD.glb[@HOST:PORT]` parsed, its frames the ones `render --avatar HEAD.glb` writes, a
// head that cannot be the person refused with the reason, and `run` tracking a Live Link take on
// that head live, through the command lines, against the simulator's truth. The enrolment on that
// head (`enrol` then `run` with what it wrote) is the slow sibling, enrol_real_head_slow_test.cc.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/live/scene.h"
#include "facecast/capture/live/sources.h"
#include "real_head_cli_fixture.h"

namespace facecast::capture::live {
namespace {

namespace fs = std::filesystem;
using cli_testing::FreePort;
using cli_testing::Slurp;
using real_head_testing::Describe;
using real_head_testing::JudgeLowerFace;
using real_head_testing::LowerFace;
using real_head_testing::RealHeadCli;

TEST(RealHeadSpec, AGltfHeadIsThePersonAndASeedStaysASeed) {
  auto head = ParseRgbdSpec("synthetic:../heads/face cap.GLB@127.0.0.1:9301");
  ASSERT_TRUE(head.ok()) << head.message();
  EXPECT_EQ(head->kind, RgbdSpec::Kind::kSynthetic);
  EXPECT_EQ(head->head, fs::path("../heads/face cap.GLB"));
  EXPECT_EQ(head->scene_host, "127.0.0.1");
  EXPECT_EQ(head->scene_port, 9301);
  EXPECT_EQ(SyntheticPerson(*head), "../heads/face cap.GLB");
  // A path may hold an '@': the scene stream is after the last one.
  auto at = ParseRgbdSpec("synthetic:me@home/head.gltf@[::1]:9000");
  ASSERT_TRUE(at.ok()) << at.message();
  EXPECT_EQ(at->head, fs::path("me@home/head.gltf"));
  EXPECT_EQ(at->scene_port, 9000);
  auto at_alone = ParseRgbdSpec("synthetic:me@home/head.gltf");
  ASSERT_TRUE(at_alone.ok()) << at_alone.message();
  EXPECT_EQ(at_alone->head, fs::path("me@home/head.gltf"));
  EXPECT_TRUE(at_alone->scene_host.empty());
  auto alone = ParseRgbdSpec("synthetic:head.glb");  // Its own random performance.
  ASSERT_TRUE(alone.ok()) << alone.message();
  EXPECT_EQ(alone->head, fs::path("head.glb"));
  EXPECT_TRUE(alone->scene_host.empty());
  auto seed = ParseRgbdSpec("synthetic:7@127.0.0.1:9301");
  ASSERT_TRUE(seed.ok());
  EXPECT_TRUE(seed->head.empty());
  EXPECT_EQ(seed->seed, 7u);
  EXPECT_EQ(SyntheticPerson(*seed), "avatar 7");
  const std::string why = ParseRgbdSpec("synthetic:head.obj").message();
  EXPECT_NE(why.find("HEAD.glb a glTF head (.glb/.gltf), got 'head.obj'"), std::string::npos)
      << why;
}

// What the live camera shows of the real head is what `render --avatar HEAD.glb` writes for the
// same weights (the headset body, its seat, the texture, the noise: one seed), so the offline
// pipeline can be run on exactly what the live one saw; and the enrolment's outside camera sees
// the whole face from 45 cm.
TEST_F(RealHeadCli, TheLiveCameraShowsWhatRenderWrites) {
  ASSERT_EQ(Sh(Capture("render --avatar " + assets_.head.string() +
                       " --neutral --frames 1 --out rendered >render.out 2>render.err")),
            0)
      << Slurp(dir_ / "render.err");
  auto rendered = face::SequenceReader::Open(dir_ / "rendered");
  ASSERT_TRUE(rendered.ok()) << rendered.message();
  face::RgbdFrame offline;
  ASSERT_TRUE((*rendered)->Read(0, &offline).ok());

  const int port = FreePort();
  auto spec = ParseRgbdSpec(Synthetic(port));
  ASSERT_TRUE(spec.ok()) << spec.message();
  auto source = OpenRgbdSource(*spec);
  ASSERT_TRUE(source.ok()) << source.message();
  auto sender = SceneSender::Open("127.0.0.1:" + std::to_string(port));
  ASSERT_TRUE(sender.ok()) << sender.message();
  HeadPose still;
  ASSERT_TRUE((*sender)->Send(0, {}, still).ok());  // The neutral face.
  face::RgbdFrame live;
  bool end = true;
  ASSERT_TRUE((*source)->Next(&live, &end).ok());
  EXPECT_FALSE(end);
  ASSERT_EQ(live.depth.size(), offline.depth.size());
  const int valid = cv::countNonZero(live.depth);
  const int different = cv::countNonZero(live.depth != offline.depth);
  std::printf("live head-mounted frame: %d depth pixels, %d differ from render's\n", valid,
              different);
  EXPECT_GT(valid, 10000);
  EXPECT_EQ(different, 0);
  // The colour shows the head's texture through the same lighting (render's is frame 0 at t = 0;
  // the live frame's light has drifted for its own time): close, not equal.
  cv::Mat diff;
  cv::absdiff(live.color, offline.color, diff);
  const double colour_diff = cv::mean(diff)[0];
  std::printf("colour: mean difference %.2f of 255 (blue)\n", colour_diff);
  EXPECT_LT(colour_diff, 12.0);

  // enrol's camera: outside the headset, nothing hidden, the face about 45 cm away.
  const int outside_port = FreePort();
  RgbdOpenOptions outside;
  outside.outside = true;
  auto stand = OpenRgbdSource(*ParseRgbdSpec(Synthetic(outside_port)), outside);
  ASSERT_TRUE(stand.ok()) << stand.message();
  auto to_stand = SceneSender::Open("127.0.0.1:" + std::to_string(outside_port));
  ASSERT_TRUE(to_stand.ok());
  ASSERT_TRUE((*to_stand)->Send(0, {}, still).ok());
  face::RgbdFrame front;
  ASSERT_TRUE((*stand)->Next(&front, &end).ok());
  double nearest_mm = 1e9;
  for (int y = 0; y < front.depth.rows; ++y)
    for (int x = 0; x < front.depth.cols; ++x)
      if (const auto d = front.depth.at<std::uint16_t>(y, x); d > 0)
        nearest_mm = std::min(nearest_mm, static_cast<double>(d));
  // The face's upper half (eyes, brows) is in view: depth pixels in the image's top third.
  const int top = cv::countNonZero(front.depth.rowRange(0, front.depth.rows / 3));
  std::printf("outside frame: nose tip %.0f mm away, %d depth pixels in the top third\n",
              nearest_mm, top);
  EXPECT_GT(nearest_mm, 380);
  EXPECT_LT(nearest_mm, 460);
  EXPECT_GT(top, 1000);
}

// The live camera's tests that need no real head.
class LiveCameraCli : public cli_testing::LiveCliTest {
 protected:
  LiveCameraCli() : LiveCliTest("facecast_live_camera_cli_") {}
};
// The avatar form keeps its old placement (capture/live/README.md, "Why a scene stream"): the
// whole face at the nominal pose, as `render --seed SEED --no-hmd --seat-mm 0 --seat-deg 0`.
TEST_F(LiveCameraCli, TheAvatarFormIsPlacedAsRenderWithoutTheHeadset) {
  ASSERT_EQ(Sh(Capture("render --seed 7 --neutral --frames 1 --no-hmd --seat-mm 0 --seat-deg 0 "
                       "--out rendered >render.out 2>render.err")),
            0)
      << Slurp(dir_ / "render.err");
  auto rendered = face::SequenceReader::Open(dir_ / "rendered");
  ASSERT_TRUE(rendered.ok()) << rendered.message();
  face::RgbdFrame offline;
  ASSERT_TRUE((*rendered)->Read(0, &offline).ok());
  const int port = FreePort();
  auto source = OpenRgbdSource(*ParseRgbdSpec("synthetic:7@127.0.0.1:" + std::to_string(port)));
  ASSERT_TRUE(source.ok()) << source.message();
  auto sender = SceneSender::Open("127.0.0.1:" + std::to_string(port));
  ASSERT_TRUE(sender.ok()) << sender.message();
  ASSERT_TRUE((*sender)->Send(0, {}, HeadPose{}).ok());
  face::RgbdFrame live;
  bool end = true;
  ASSERT_TRUE((*source)->Next(&live, &end).ok());
  ASSERT_EQ(live.depth.size(), offline.depth.size());
  EXPECT_GT(cv::countNonZero(live.depth), 10000);
  EXPECT_EQ(cv::countNonZero(live.depth != offline.depth), 0);
}

// A head that cannot be the camera's person stops enrol (and run) before anything starts, naming
// the file and what it lacks.
TEST_F(LiveCameraCli, AHeadThatCannotBeThePersonSaysWhy) {
  const auto refuse = [&](const std::string& head) {
    EXPECT_EQ(Sh(Capture("enrol --strain udp://127.0.0.1:" + std::to_string(FreePort()) +
                         " --rgbd synthetic:" + head + "@127.0.0.1:" + std::to_string(FreePort()) +
                         " --out me >e.out 2>e.err")),
              1);
    EXPECT_FALSE(fs::exists(dir_ / "me"));
    return Slurp(dir_ / "e.err");
  };
  std::string err = refuse("missing.glb");
  EXPECT_NE(err.find("--rgbd synthetic:missing.glb: no such file"), std::string::npos) << err;
  {
    std::ofstream broken(dir_ / "broken.glb");
    broken << "not a glb at all";
  }
  err = refuse("broken.glb");
  EXPECT_NE(err.find("--rgbd synthetic:broken.glb: "), std::string::npos) << err;
  EXPECT_NE(err.find("broken.glb"), err.rfind("broken.glb")) << "the loader names the file too";
  // A glTF with morph targets, none of them ARKit-named (a Khronos sample, FACECAST_ASSETS_REF).
  const real_head_testing::RealHeadAssets assets = real_head_testing::FindRealHeadAssets();
  const fs::path cube = assets.root / "gltf/khronos/AnimatedMorphCube/AnimatedMorphCube.glb";
  if (assets.ok() && fs::exists(cube)) {
    err = refuse(cube.string());
    EXPECT_NE(err.find("no mesh primitive with ARKit-named morph targets"), std::string::npos)
        << err;
  }
  // ARKit-named targets, but only the upper face's: the mouth would never move.
  face::FaceModel upper = face::GenerateFaceModel();
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) upper.has_expression[c] = false;
  ASSERT_TRUE(face::WriteGlbAvatar(upper, {}, dir_ / "upper.glb").ok());
  err = refuse("upper.glb");
  EXPECT_NE(err.find("none of its morph targets is a lower-face ARKit channel"), std::string::npos)
      << err;
}

// `run` on the real head, live, with the head's own rig as the face model (the true rig: what
// separates the live path's errors from a personal model's, capture/face/README.md): the Live
// Link take performed by `simulate --live`, the lower face the camera thread tracked (strain.csv's
// b.*, what each published sample was mapped with) against the simulator's truth, and the same
// recorded frames tracked offline by `track`.
TEST_F(RealHeadCli, RunTracksARealHeadLive) {
  ASSERT_EQ(Sh(Capture("simulate --out w0 --subject 0 --wearing 0 --duration 20 >/dev/null 2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("train --recording w0/performance.csv --reference w0/sequence.csv --out "
                       "user.model >/dev/null 2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("simulate --out w1 --subject 0 --wearing 1 --duration 5 >/dev/null 2>&1")),
            0);
  ASSERT_EQ(Sh(Capture("calibrate --model user.model --recording w1/sequence.csv --out w1.calib "
                       ">/dev/null 2>&1")),
            0);
  ASSERT_EQ(
      RunLive("--model user.model --face " + assets_.head.string() + " --calibration w1.calib", 11,
              8),
      0)
      << Slurp(dir_ / "run.err");
  const std::string err = Slurp(dir_ / "run.err");
  EXPECT_NE(err.find("run: preparing the synthetic camera (" + assets_.head.string() + ")"),
            std::string::npos)
      << err;
  ASSERT_EQ(Sh(Capture("track --face " + assets_.head.string() +
                       " --sequence rec/rgbd --no-landmarks --out offline.csv >track.out "
                       "2>track.err")),
            0)
      << Slurp(dir_ / "track.err");
  auto frames = face::SequenceReader::Open(dir_ / "rec/rgbd");
  ASSERT_TRUE(frames.ok()) << frames.message();
  const LowerFace live = JudgeLowerFace(dir_ / "rec/strain.csv", "b.", dir_ / "truth.csv", 1.0);
  const LowerFace offline = JudgeLowerFace(dir_ / "offline.csv", "b.", dir_ / "truth.csv", 1.0);
  const LowerFace published =
      JudgeLowerFace(dir_ / "rec/coefficients.csv", "x.", dir_ / "truth.csv", 1.0);
  std::printf(
      "run on facecap_plain (true rig, facial.csv 8 s, load %.1f): %d camera frames; tracked "
      "live: %s; the recorded frames offline: %s; published (through the 20 s strain model's "
      "map): %s\n",
      real_head_testing::LoadAverage(), (*frames)->frame_count(), Describe(live).c_str(),
      Describe(offline).c_str(), Describe(published).c_str());
  EXPECT_GT((*frames)->frame_count(), 40) << "fewer than 5 camera frames a second";
  EXPECT_GT(live.rows, 600);  // Every strain sample after the first second.
  // The true rig through the headset tracks facial.csv at 0.026 (capture/face/README.md); live the
  // b is held between camera frames (16-19 a second here: 0.033, offline 0.030). The bounds leave
  // room for a loaded machine's slower camera (at 10 frames a second the same rig read 0.072 on 30
  // s of the take) and still fail a wrong head, texture or pose (a personal model unrigged: 0.10+).
  EXPECT_LT(live.rmse, 0.08);
  EXPECT_LT(offline.rmse, 0.07);
  EXPECT_GT(offline.correlation, 0.5);
}

}  // namespace
}  // namespace facecast::capture::live
