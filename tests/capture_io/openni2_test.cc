// OpenNi2Source (capture/face/README.md, "OpenNI2 cameras") through libopenni2 itself. Without a
// camera on this machine the tests use what OpenNI2 ships: "no device" must say so; OpenNI2's
// Dummy driver (libDummyDevice, a real driver loaded by the library) draws a known pattern, which
// the frames must reproduce pixel for pixel (depth units, stride, RGB -> BGR, timestamps); and a
// .oni recording made from it with openni::Recorder must open as a recording.
#include <OpenNI.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <thread>

#include "counting_allocator.h"
#include "facecast/capture/face/openni2_source.h"

namespace facecast::capture::face {
namespace {

#define SKIP_WITHOUT_OPENNI2() \
  if (!HaveOpenNi2()) GTEST_SKIP() << "this build has no OpenNI2"

int DeviceCount() {
  openni::OpenNI::initialize();
  openni::Array<openni::DeviceInfo> devices;
  openni::OpenNI::enumerateDevices(&devices);
  return devices.getSize();
}

Result<std::unique_ptr<OpenNi2Source>> OpenDummy() {
  OpenNi2Options options;
  options.uri = "Dummy";
  return OpenNi2Source::Open(options);
}

TEST(OpenNi2SourceTest, SaysSoWhenThereIsNoDevice) {
  if (!HaveOpenNi2()) {
    auto source = OpenOpenNi2Source("");
    ASSERT_FALSE(source.ok());
    EXPECT_NE(source.message().find("this build has no OpenNI2"), std::string::npos);
    return;
  }
  if (DeviceCount() > 0) GTEST_SKIP() << "an OpenNI2 device is plugged in";
  auto source = OpenOpenNi2Source("");
  ASSERT_FALSE(source.ok());
  EXPECT_NE(source.message().find("OpenNI2: no RGB-D device found"), std::string::npos)
      << source.message();
  EXPECT_NE(source.message().find("--rgbd synthetic"), std::string::npos) << source.message();
}

TEST(OpenNi2SourceTest, NamesAUriOrFileThatDoesNotOpen) {
  SKIP_WITHOUT_OPENNI2();
  auto missing = OpenOpenNi2Source("/nonexistent/facecast/take.oni");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.message().find("no such recording: /nonexistent/facecast/take.oni"),
            std::string::npos)
      << missing.message();
  auto bad = OpenOpenNi2Source("1d27/0601@99/99");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("cannot open '1d27/0601@99/99'"), std::string::npos)
      << bad.message();
}

// The Dummy driver's frames (OpenNI2's Source/Drivers/DummyDevice): depth frame k (timestamp
// k·33 ms) has row 0 at 2000 mm and a disc of radius √70 around (k−1, k−1) with depth
// 1000 + 3·(x − y) mm; colour has pixel (0, 0) pure blue and a disc around (160 − 3(j−1),
// 120 + (j−1)) coloured r = 255·x/320, g = 255·y/240, b = 255·(320 − x)/320.
TEST(OpenNi2SourceTest, DummyDeviceFramesMatchTheDriversPattern) {
  SKIP_WITHOUT_OPENNI2();
  auto source = OpenDummy();
  if (!source.ok()) GTEST_SKIP() << "OpenNI2's Dummy driver is not installed: " << source.message();
  const OpenNi2Source& s = **source;
  EXPECT_EQ(s.info().uri, "Dummy");
  EXPECT_FALSE(s.info().playback);
  EXPECT_FALSE(s.info().registered);  // The Dummy driver has no registration.
  EXPECT_TRUE(s.info().assumed_fov);  // ... and no field of view.
  const CameraIntrinsics& k = s.intrinsics();
  EXPECT_EQ(k.width, 320);
  EXPECT_EQ(k.height, 240);
  EXPECT_NEAR(k.fx, 160.0 / std::tan(29.0 * M_PI / 180.0), 1e-9);
  EXPECT_NEAR(k.fy, 120.0 / std::tan(22.5 * M_PI / 180.0), 1e-9);
  EXPECT_DOUBLE_EQ(k.depth_unit_m, 0.001);

  RgbdFrame frame;
  double last_time = -1.0;
  int disc_frames = 0;
  for (int n = 0; n < 8; ++n) {
    bool end = false;
    const Status status = (*source)->Next(&frame, &end);
    ASSERT_TRUE(status.ok()) << status.message();
    ASSERT_FALSE(end);
    ASSERT_EQ(frame.depth.type(), CV_16UC1);
    ASSERT_EQ(frame.color.type(), CV_8UC3);
    ASSERT_EQ(frame.depth.size(), cv::Size(320, 240));
    ASSERT_EQ(frame.color.size(), cv::Size(320, 240));
    EXPECT_GT(frame.time_s, last_time);
    last_time = frame.time_s;
    const double index = frame.time_s / 0.033;
    ASSERT_NEAR(index, std::round(index), 1e-6) << frame.time_s;
    const int f = static_cast<int>(std::round(index));
    for (int x = 0; x < 320; ++x) ASSERT_EQ(frame.depth.at<std::uint16_t>(0, x), 2000) << x;
    const int c = f - 1;  // The depth disc's centre, while it has not bounced (f < 240).
    if (c >= 3) {
      ++disc_frames;
      EXPECT_EQ(frame.depth.at<std::uint16_t>(c, c), 1000);
      EXPECT_EQ(frame.depth.at<std::uint16_t>(c, c + 2), 1006);  // (row, col): x − y = 2.
      EXPECT_EQ(frame.depth.at<std::uint16_t>(c + 2, c), 994);
      EXPECT_EQ(frame.depth.at<std::uint16_t>(c + 9, c), 0);  // Outside the disc.
    }
    EXPECT_EQ(frame.depth.at<std::uint16_t>(200, 300), 0);

    // Colour: BGR order, pixel (0, 0) blue; every other lit pixel has the formula's colour.
    EXPECT_EQ(frame.color.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));
    int lit = 0;
    double sx = 0;
    double sy = 0;
    for (int y = 0; y < 240; ++y) {
      for (int x = 0; x < 320; ++x) {
        if (x == 0 && y == 0) continue;
        const cv::Vec3b bgr = frame.color.at<cv::Vec3b>(y, x);
        if (bgr == cv::Vec3b(0, 0, 0)) continue;
        ++lit;
        sx += x;
        sy += y;
        const auto channel = [](double value) {
          return static_cast<std::uint8_t>(static_cast<int>(value));
        };
        ASSERT_EQ(bgr[2], channel(255 * (x / 320.0))) << x << "," << y;
        ASSERT_EQ(bgr[1], channel(255 * (y / 240.0))) << x << "," << y;
        ASSERT_EQ(bgr[0], channel(255 * ((320 - x) / 320.0))) << x << "," << y;
      }
    }
    // A whole disc (|d|² < 70: 221 integer points), where the drawing has not left the image,
    // centred on the driver's path.
    if (lit == 221) {
      const int cx = static_cast<int>(std::lround(sx / lit));
      const int cy = static_cast<int>(std::lround(sy / lit));
      const int expected_dx = 3 * (cy - 120);
      EXPECT_EQ(160 - cx, expected_dx) << cx << "," << cy;
    }
  }
  EXPECT_GE(disc_frames, 5);
}

// Our part of Next() (wrapping the driver's buffers, copying, RGB -> BGR) reuses the caller's
// frame buffers and allocates nothing; OpenNI2 itself does allocate per frame (measured with the
// counting allocator: one operator new per readFrame and one per waitForAnyStream call, and more
// in its own threads while frames arrive), which the count printed here includes.
TEST(OpenNi2SourceTest, NextReusesTheCallersBuffers) {
  SKIP_WITHOUT_OPENNI2();
  auto source = OpenDummy();
  if (!source.ok()) GTEST_SKIP() << "OpenNI2's Dummy driver is not installed: " << source.message();
  RgbdFrame frame;
  bool end = false;
  for (int i = 0; i < 2; ++i) ASSERT_TRUE((*source)->Next(&frame, &end).ok());  // Sizes the Mats.
  const void* depth_buffer = frame.depth.data;
  const void* color_buffer = frame.color.data;
  const long before = facecast::testing::AllocationCount();
  constexpr int kFrames = 6;
  for (int i = 0; i < kFrames; ++i) ASSERT_TRUE((*source)->Next(&frame, &end).ok());
  const long allocations = facecast::testing::AllocationCount() - before;
  EXPECT_EQ(frame.depth.data, depth_buffer);
  EXPECT_EQ(frame.color.data, color_buffer);
  // A reallocated 320x240 image would be a large block per frame; OpenNI2's own bookkeeping is a
  // handful of small ones. Bound it so a copy that starts allocating shows.
  EXPECT_LE(allocations, 8L * kFrames);
  std::cout << allocations << " operator new calls in " << kFrames
            << " frames, all inside OpenNI2\n";
}

enum class RecordOutcome { kRecorded, kNoDummy, kFailed, kDeadlocked };

// Ten frames of the Dummy device recorded with OpenNI2's own Recorder into `path`, in a child
// process: under load libOpenNI2 (2.2.0.33) now and then deadlocks between the Recorder and the
// Dummy driver's drawing thread (both wait on the library's own mutexes), which would hang the
// test. A child that has not finished in 20 s is killed and the recording tried again. The
// recording is only this test's input; Facecast itself never records.
RecordOutcome RecordDummyOni(const std::filesystem::path& path) {
  for (int attempt = 0; attempt < 3; ++attempt) {
    const pid_t child = ::fork();
    if (child < 0) return RecordOutcome::kFailed;
    if (child == 0) {
      auto step = [](openni::Status status) {
        if (status != openni::STATUS_OK) ::_exit(1);
      };
      openni::OpenNI::initialize();
      openni::Device device;
      if (device.open("Dummy") != openni::STATUS_OK) ::_exit(2);
      openni::VideoStream depth;
      openni::VideoStream color;
      step(depth.create(device, openni::SENSOR_DEPTH));
      step(color.create(device, openni::SENSOR_COLOR));
      step(depth.start());
      step(color.start());
      openni::Recorder recorder;
      step(recorder.create(path.c_str()));
      step(recorder.attach(depth));
      step(recorder.attach(color));
      step(recorder.start());
      for (int i = 0; i < 10; ++i) {
        openni::VideoFrameRef frame;
        step(depth.readFrame(&frame));
      }
      recorder.stop();
      recorder.destroy();
      ::_exit(0);  // The file is closed; tearing the streams down is where the library can hang.
    }
    for (int waited_ms = 0; waited_ms < 20000; waited_ms += 50) {
      int status = 0;
      if (::waitpid(child, &status, WNOHANG) == child) {
        if (!WIFEXITED(status)) return RecordOutcome::kFailed;
        if (WEXITSTATUS(status) == 2) return RecordOutcome::kNoDummy;
        return WEXITSTATUS(status) == 0 ? RecordOutcome::kRecorded : RecordOutcome::kFailed;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
    std::cout << "openni::Recorder hung (attempt " << attempt + 1
              << " of 3); killed, trying again\n";
  }
  return RecordOutcome::kDeadlocked;
}

TEST(OpenNi2SourceTest, AnOniRecordingOpensAsARecording) {
  SKIP_WITHOUT_OPENNI2();
  const auto path = std::filesystem::temp_directory_path() /
                    ("facecast_openni2_" + std::to_string(::getpid()) + ".oni");
  switch (RecordDummyOni(path)) {
    case RecordOutcome::kRecorded:
      break;
    case RecordOutcome::kNoDummy:
      GTEST_SKIP() << "no Dummy driver";
    case RecordOutcome::kFailed:
      FAIL()
          << "recording the Dummy device with openni::Recorder failed (a step returned an error)";
    case RecordOutcome::kDeadlocked:
      GTEST_SKIP() << "openni::Recorder deadlocked three times against the Dummy driver's thread "
                      "(a lock-order bug in Debian 12's libOpenNI2, seen under load); nothing to "
                      "play back";
  }
  ASSERT_GT(std::filesystem::file_size(path), 100000u);

  OpenNi2Options options;
  options.uri = path.string();
  options.frame_timeout = std::chrono::milliseconds(1500);
  auto source = OpenNi2Source::Open(options);
  ASSERT_TRUE(source.ok()) << source.message();
  EXPECT_TRUE((*source)->info().playback);
  EXPECT_GE((*source)->info().recorded_frames, 5);
  EXPECT_LE((*source)->info().recorded_frames, 11);
  EXPECT_EQ((*source)->intrinsics().width, 320);
  EXPECT_EQ((*source)->intrinsics().height, 240);
  // Debian 12's libOniFile (OpenNI2 2.2.0.33) opens such a recording and counts its frames but
  // delivers none of them (its player thread never hands a frame to the stream; seeking hangs
  // too). When a frame does come it must be the Dummy's; when none comes, Next must say so within
  // the timeout instead of hanging.
  RgbdFrame frame;
  bool end = false;
  const Status status = (*source)->Next(&frame, &end);
  if (status.ok()) {
    ASSERT_FALSE(end);
    EXPECT_EQ(frame.depth.at<std::uint16_t>(0, 5), 2000);
    std::cout << "libOniFile played the recording back\n";
  } else {
    EXPECT_NE(status.message().find("no depth frame from"), std::string::npos) << status.message();
    EXPECT_NE(status.message().find("within 1500 ms"), std::string::npos) << status.message();
    std::cout << "libOniFile delivered no frame: " << status.message() << "\n";
  }
  source->reset();
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace facecast::capture::face
