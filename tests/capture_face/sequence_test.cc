// Recorded sequences (write/read round trip, faults reported per frame), intrinsics JSON, the
// synthetic camera's geometry against the model, and the live-camera backend report.
#include "facecast/capture/face/sequence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "face_test_util.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/shared/files.h"

namespace facecast::capture::face {
namespace {

std::filesystem::path TempDir(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() /
             ("facecast_seq_test_" + std::to_string(::getpid()) + "_" + name);
  std::filesystem::remove_all(dir);
  return dir;
}

const FaceModel& Avatar() {
  static const FaceModel model = MakeAvatar(GenerateFaceModel(), 5);
  return model;
}

TEST(Sequence, WritesAndReadsBackEveryFrame) {
  const auto dir = TempDir("roundtrip");
  SyntheticCamera camera(Avatar(), SyntheticCameraOptions{});
  auto writer = SequenceWriter::Create(dir, camera.intrinsics());
  ASSERT_TRUE(writer.ok()) << writer.message();
  std::vector<RgbdFrame> frames(3);
  const auto performance = RandomPerformance(4, 3, 30.0);
  for (int f = 0; f < 3; ++f) {
    camera.Render(performance[f], Eigen::Isometry3f::Identity(), f / 30.0, &frames[f]);
    ASSERT_TRUE((*writer)->Add(frames[f]).ok());
    (*writer)->AddTruth(f / 30.0, performance[f]);
  }
  ASSERT_TRUE((*writer)->Finish().ok());
  auto reader = SequenceReader::Open(dir);
  ASSERT_TRUE(reader.ok()) << reader.message();
  ASSERT_EQ((*reader)->frame_count(), 3);
  EXPECT_EQ((*reader)->intrinsics().width, 320);
  for (int f = 0; f < 3; ++f) {
    RgbdFrame back;
    bool end = false;
    ASSERT_TRUE((*reader)->Next(&back, &end).ok());
    ASSERT_FALSE(end);
    EXPECT_NEAR(back.time_s, f / 30.0, 1e-6);
    EXPECT_EQ(cv::norm(back.depth, frames[f].depth, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(back.color, frames[f].color, cv::NORM_INF), 0.0);
  }
  RgbdFrame none;
  bool end = false;
  ASSERT_TRUE((*reader)->Next(&none, &end).ok());
  EXPECT_TRUE(end);
  EXPECT_TRUE(std::filesystem::exists(dir / "truth.csv"));
  std::filesystem::remove_all(dir);
}

TEST(Sequence, MissingOrCorruptFrameFailsOnlyThatFrame) {
  const auto dir = TempDir("faults");
  SyntheticCamera camera(Avatar(), Clean());
  auto writer = SequenceWriter::Create(dir, camera.intrinsics());
  ASSERT_TRUE(writer.ok());
  RgbdFrame frame;
  for (int f = 0; f < 3; ++f) {
    camera.Render({}, Eigen::Isometry3f::Identity(), f / 30.0, &frame);
    ASSERT_TRUE((*writer)->Add(frame).ok());
  }
  ASSERT_TRUE((*writer)->Finish().ok());
  std::filesystem::remove(DepthPath(dir, 0));
  ASSERT_TRUE(WriteFileAtomically(ColorPath(dir, 1), "not a png").ok());
  auto reader = SequenceReader::Open(dir);
  ASSERT_TRUE(reader.ok());
  RgbdFrame out;
  bool end = false;
  Status s0 = (*reader)->Next(&out, &end);
  ASSERT_FALSE(s0.ok());
  EXPECT_NE(s0.message().find("000000.png"), std::string::npos) << s0.message();
  Status s1 = (*reader)->Next(&out, &end);
  ASSERT_FALSE(s1.ok());
  EXPECT_NE(s1.message().find("not a readable PNG"), std::string::npos) << s1.message();
  EXPECT_TRUE((*reader)->Next(&out, &end).ok());
  EXPECT_FALSE(end);
  std::filesystem::remove_all(dir);
}

TEST(Sequence, BadIntrinsicsAndTimestampsNameTheProblem) {
  const auto dir = TempDir("bad");
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(WriteFileAtomically(
                  dir / "intrinsics.json",
                  R"({"width": 320, "height": 240, "fx": "big", "fy": 300, "cx": 1, "cy": 1})")
                  .ok());
  ASSERT_TRUE(WriteFileAtomically(dir / "timestamps.txt", "# frame time_s\n000000 0.0\n").ok());
  auto r = SequenceReader::Open(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("'fx'"), std::string::npos) << r.message();
  ASSERT_TRUE(SaveIntrinsics(CameraIntrinsics{}, dir / "intrinsics.json").ok());
  ASSERT_TRUE(
      WriteFileAtomically(dir / "timestamps.txt", "# frame time_s\n000000 0.0\n000001 zero\n")
          .ok());
  r = SequenceReader::Open(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("timestamps.txt:3"), std::string::npos) << r.message();
  ASSERT_TRUE(WriteFileAtomically(dir / "timestamps.txt", "000000 0.5\n000001 0.1\n").ok());
  EXPECT_FALSE(SequenceReader::Open(dir).ok());
  std::filesystem::remove_all(dir);
}

TEST(SyntheticCamera, DepthAgreesWithTheModelGeometry) {
  SyntheticCamera camera(Avatar(), Clean());
  RgbdFrame frame;
  std::array<float, kChannelCount> w{};
  w[*ChannelIndex("jawOpen")] = 0.4f;
  camera.Render(w, Eigen::Isometry3f::Identity(), 0.0, &frame);
  const CameraIntrinsics& k = camera.intrinsics();
  // Every visible lower-lip and skin vertex near the image centre: rendered depth == its camera z.
  int checked = 0;
  for (std::size_t v = 0; v < camera.vertices().size(); ++v) {
    if (Avatar().parts[v] == VertexPart::kMouthInterior) continue;
    const Eigen::Vector3f p = camera.CameraFromModel() * camera.vertices()[v];
    const int u = static_cast<int>(std::lround(k.fx * p.x() / p.z() + k.cx));
    const int row = static_cast<int>(std::lround(k.fy * p.y() / p.z() + k.cy));
    if (u < 100 || u > 220 || row < 60 || row > 200) continue;
    const Eigen::Vector3f n = camera.CameraFromModel().linear() * Avatar().neutral.normals[v];
    if (n.z() > -0.7f) continue;  // Only surfaces facing the camera (no occlusion, no slope error).
    const double depth = frame.depth.at<std::uint16_t>(row, u) * k.depth_unit_m;
    if (depth == 0.0 || std::abs(depth - p.z()) > 0.01) continue;  // Occluded by something nearer.
    EXPECT_NEAR(depth, p.z(), 0.0015) << "vertex " << v;
    ++checked;
  }
  EXPECT_GT(checked, 200);
  // The camera is 15 cm in front of the mouth.
  const Eigen::Vector3f mouth = camera.CameraFromModel() * MouthCentre(Avatar());
  EXPECT_NEAR(mouth.z(), 0.15f, 1e-5f);
  EXPECT_NEAR(mouth.x(), 0.0f, 1e-5f);
}

TEST(SyntheticCamera, NoiseHasTheRequestedSpreadAndHolesAppear) {
  SyntheticCamera clean(Avatar(), Clean());
  SyntheticCameraOptions noisy_options;
  noisy_options.depth_noise_mm = 1.0;
  noisy_options.dropout = 0.01;
  noisy_options.grazing_cos = 0.0;  // Only random drop-outs make holes here.
  SyntheticCamera noisy(Avatar(), noisy_options);
  RgbdFrame a, b;
  clean.Render({}, Eigen::Isometry3f::Identity(), 0.0, &a);
  noisy.Render({}, Eigen::Isometry3f::Identity(), 0.0, &b);
  double sum = 0.0, sum2 = 0.0;
  int n = 0, holes = 0, valid = 0;
  for (int y = 100; y < 140; ++y) {
    for (int x = 120; x < 200; ++x) {
      const int da = a.depth.at<std::uint16_t>(y, x), db = b.depth.at<std::uint16_t>(y, x);
      if (da == 0) continue;
      ++valid;
      if (db == 0) {
        ++holes;
        continue;
      }
      const double d = db - da;
      sum += d;
      sum2 += d * d;
      ++n;
    }
  }
  ASSERT_GT(n, 1000);
  const double sd = std::sqrt(sum2 / n - (sum / n) * (sum / n));
  EXPECT_GT(sd, 0.7);  // 1 mm at 15 cm, quantised to 1 mm, a bit more/less with depth.
  EXPECT_LT(sd, 1.6);
  EXPECT_GT(holes, valid / 200);  // 1 % expected.
  EXPECT_LT(holes, valid / 50);
}

TEST(LiveCamera, SaysWhichDepthBackendsOpenCvHas) {
  const std::string description = DescribeDepthBackends();
  EXPECT_NE(description.find("OpenNI2"), std::string::npos) << description;
  auto camera = OpenLiveDepthCamera(0);
  if (!camera.ok()) {
    EXPECT_NE(camera.message().find("VideoCapture depth backends"), std::string::npos)
        << camera.message();
  }
}

}  // namespace
}  // namespace facecast::capture::face
