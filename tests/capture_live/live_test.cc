// facecast::capture_live units: the seqlock under contention, the source specs and their frames'
// stamps, the scene datagram.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <random>
#include <thread>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/sequence.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/live/scene.h"
#include "facecast/capture/live/seqlock.h"
#include "facecast/capture/live/sources.h"
#include "facecast/shared/clock.h"

namespace facecast::capture::live {
namespace {

struct Wide {
  std::uint64_t values[17];  // Not a multiple of a cache line: tears would show.
};

TEST(Seqlock, ReadersNeverSeeATornValue) {
  Seqlock<Wide> lock;
  std::atomic<bool> stop{false};
  std::atomic<long> reads{0}, torn{0};
  std::atomic<int> started{0};
  std::vector<std::thread> readers;
  readers.reserve(2);
  for (int r = 0; r < 2; ++r) {
    readers.emplace_back([&] {
      ++started;
      Wide w;
      std::uint64_t last_version = 0;
      while (!stop.load()) {
        const std::uint64_t version = lock.Load(&w);
        for (std::uint64_t v : w.values) torn += v != w.values[0] ? 1 : 0;
        // The value is the one its version says (the writer stores k at store number k).
        if (version > 0 && w.values[0] != version) ++torn;
        if (version < last_version) ++torn;  // Never goes back.
        last_version = version;
        ++reads;
      }
    });
  }
  // On a loaded machine the readers may start late: write only once they run, and go on until
  // they have read many times while the writer was writing (200000 stores at the least).
  while (started.load() < 2) std::this_thread::yield();
  Wide w;
  std::uint64_t k = 0;
  while (k < 200000 || (reads.load() < 10000 && k < 100000000)) {
    ++k;
    for (auto& v : w.values) v = k;
    lock.Store(w);
  }
  const long reads_while_writing = reads.load();
  stop = true;
  for (auto& t : readers) t.join();
  EXPECT_EQ(torn.load(), 0);
  EXPECT_GE(reads_while_writing, 10000);
  EXPECT_EQ(lock.version(), k);
  Wide last;
  EXPECT_EQ(lock.Load(&last), k);
  EXPECT_EQ(last.values[16], k);
}

TEST(Doorbell, WakesTheWaiterAndTimesOut) {
  Doorbell bell;
  const std::uint32_t seen = bell.value();
  // Nobody rings: Wait returns (after the timeout) and nothing changed.
  bell.Wait(seen, std::chrono::milliseconds(20));
  EXPECT_EQ(bell.value(), seen);
  std::atomic<bool> woke{false};
  std::thread waiter([&] {
    while (bell.value() == seen) bell.Wait(seen, std::chrono::seconds(30));
    woke = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_FALSE(woke.load());
  bell.Ring();
  waiter.join();  // Would take 30 s (and the test's timeout) if the ring were lost.
  EXPECT_TRUE(woke.load());
  EXPECT_EQ(bell.value(), seen + 1);
}

TEST(Specs, RgbdForms) {
  auto s = ParseRgbdSpec("synthetic:42@127.0.0.1:9300");
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(s->kind, RgbdSpec::Kind::kSynthetic);
  EXPECT_EQ(s->seed, 42u);
  EXPECT_EQ(s->scene_host, "127.0.0.1");
  EXPECT_EQ(s->scene_port, 9300);
  auto plain = ParseRgbdSpec("synthetic");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->seed, 1u);
  EXPECT_TRUE(plain->scene_host.empty());
  auto seq = ParseRgbdSpec("sequence:/tmp/seq");
  ASSERT_TRUE(seq.ok());
  EXPECT_EQ(seq->dir, "/tmp/seq");
  auto oni = ParseRgbdSpec("openni2:take.oni");
  ASSERT_TRUE(oni.ok());
  EXPECT_EQ(oni->kind, RgbdSpec::Kind::kOpenNi2);
  EXPECT_EQ(oni->uri, "take.oni");
  EXPECT_NE(ParseRgbdSpec("synthetic:abc").message().find("SEED"), std::string::npos);
  EXPECT_FALSE(ParseRgbdSpec("sequence:").ok());
  EXPECT_NE(ParseRgbdSpec("webcam").message().find("expected openni2"), std::string::npos);
  // No such recording here: OpenNI2's own reason, prefixed with what was asked for.
  auto camera = OpenRgbdSource(*ParseRgbdSpec("openni2:/nonexistent/take.oni"));
  ASSERT_FALSE(camera.ok());
  EXPECT_NE(camera.message().find("--rgbd openni2:/nonexistent/take.oni: "), std::string::npos)
      << camera.message();
  auto missing = OpenRgbdSource(*ParseRgbdSpec("sequence:/nonexistent/folder"));
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.message().find("/nonexistent/folder"), std::string::npos);
}

TEST(Rgbd, ASequencePlaysAtItsTimestampsThenEnds) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("facecast_live_seq_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  face::CameraIntrinsics k;
  k.width = 32;
  k.height = 24;
  auto writer = face::SequenceWriter::Create(dir, k);
  ASSERT_TRUE(writer.ok()) << writer.message();
  for (int i = 0; i < 6; ++i) {
    face::RgbdFrame f;
    f.depth = cv::Mat(24, 32, CV_16UC1, cv::Scalar(150 + i));
    f.color = cv::Mat(24, 32, CV_8UC3, cv::Scalar(10, 20, 30));
    f.time_s = 5.0 + 0.1 * i;  // Not starting at 0: playback is relative to the first frame.
    ASSERT_TRUE((*writer)->Add(f).ok());
  }
  ASSERT_TRUE((*writer)->Finish().ok());
  auto source = OpenRgbdSource(*ParseRgbdSpec("sequence:" + dir.string()));
  ASSERT_TRUE(source.ok()) << source.message();
  EXPECT_EQ((*source)->intrinsics().width, 32);
  const auto start = std::chrono::steady_clock::now();
  face::RgbdFrame frame;
  double first_s = 0;
  for (int i = 0; i < 6; ++i) {
    bool end = true;
    ASSERT_TRUE((*source)->Next(&frame, &end).ok());
    ASSERT_FALSE(end);
    EXPECT_EQ(frame.depth.at<std::uint16_t>(3, 3), 150 + i);
    // Stamped when due, as recorded, not after the reading and decoding.
    if (i == 0) first_s = frame.time_s;
    EXPECT_NEAR(frame.time_s - first_s, 0.1 * i, 1e-6) << "frame " << i;
  }
  // Frame 5 is due 0.5 s after frame 0: never early (sleep_until cannot return before).
  EXPECT_GE(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 0.49);
  bool end = false;
  EXPECT_TRUE((*source)->Next(&frame, &end).ok());
  EXPECT_TRUE(end);
  std::filesystem::remove_all(dir);
}

// A free UDP port on loopback (bound and released: nobody else here takes it meanwhile).
int FreeUdpPort() {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t length = sizeof a;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &length) != 0)
    a.sin_port = 0;
  close(fd);
  return ntohs(a.sin_port);
}

// A camera stamps a frame when it is taken. The synthetic camera on a scene stream renders the
// newest scene it has, so its stamp is when that scene arrived, however long the scene then
// waited in the socket (a camera thread busy tracking: 60 ms here) and however long the rendering
// takes. Before, the source stamped the frame when it read the scene, and the loops timed it when
// Next() returned, after rendering: 60 ms and more late here.
TEST(Rgbd, TheSyntheticCameraStampsTheSceneItShowsNotItsReadingOrRendering) {
  const int port = FreeUdpPort();
  ASSERT_GT(port, 0);
  auto spec = ParseRgbdSpec("synthetic:3@127.0.0.1:" + std::to_string(port));
  ASSERT_TRUE(spec.ok()) << spec.message();
  auto source = OpenRgbdSource(*spec);
  ASSERT_TRUE(source.ok()) << source.message();
  auto sender = SceneSender::Open("127.0.0.1:" + std::to_string(port));
  ASSERT_TRUE(sender.ok()) << sender.message();
  face::RgbdFrame frame;
  for (int i = 0; i < 6; ++i) {
    std::array<float, kChannelCount> w{};
    w[kFirstLowerChannel] = 0.1f * static_cast<float>(i);
    // Two scenes, the camera shows the newer: its arrival (right after the send) is the stamp.
    ASSERT_TRUE((*sender)->Send(2 * static_cast<std::uint64_t>(i), w, HeadPose{}).ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    const double before_s = NowSeconds();
    ASSERT_TRUE((*sender)->Send(2 * i + 1, w, HeadPose{}).ok());
    const double sent_s = NowSeconds();
    std::this_thread::sleep_for(std::chrono::milliseconds(60));  // Busy elsewhere.
    const double read_s = NowSeconds();
    bool end = true;
    ASSERT_TRUE((*source)->Next(&frame, &end).ok());
    const double returned_s = NowSeconds();
    ASSERT_FALSE(end);
    EXPECT_GT(cv::countNonZero(frame.depth), 1000);
    std::printf(
        "frame %d: stamped %+.2f ms from the newer scene's send, read %.1f ms after it, "
        "rendered in %.1f ms\n",
        i, 1e3 * (frame.time_s - sent_s), 1e3 * (read_s - sent_s), 1e3 * (returned_s - read_s));
    // Within the send (a loopback datagram arrives in microseconds; 2 ms of slack for a
    // preempted sender), never the older scene's time nor the read's.
    EXPECT_GE(frame.time_s, before_s) << "frame " << i;
    EXPECT_LE(frame.time_s, sent_s + 0.002) << "frame " << i;
  }
}

// A device's timestamps on the steady clock: known truth (the offset, 50 ppm of drift either way,
// deliveries 0.2-30 ms late, one in four read promptly), and a recording that starts again.
TEST(Rgbd, DeviceClockMapsADevicesStampsOntoTheSteadyClock) {
  for (const double drift : {-50e-6, 0.0, 50e-6}) {
    DeviceClock clock;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> late(0.002, 0.030);
    const double offset = 1234.5;  // Steady time of device time 0.
    double worst = 0;
    for (int f = 0; f < 30 * 120; ++f) {  // Two minutes at 30 fps.
      const double device_s = f / 30.0;
      const double taken_s = offset + device_s * (1 + drift);
      const double read_s = taken_s + (f % 4 == 0 ? 0.0002 : late(rng));
      const double mapped = clock.Map(device_s, read_s);
      EXPECT_LE(mapped, read_s + 1e-12);  // Never after it was read.
      if (f >= 30) worst = std::max(worst, std::abs(mapped - taken_s));
    }
    std::printf("drift %+.0f ppm: worst error after the first second %.3f ms\n", drift * 1e6,
                worst * 1e3);
    EXPECT_LT(worst, 0.001) << "drift " << drift;  // Against 2-30 ms from the read time.
  }
  // A recording played again: its device time starts at 0 again, and so does the mapping.
  DeviceClock clock;
  for (int f = 0; f < 60; ++f) clock.Map(f / 30.0, 100.0 + f / 30.0 + 0.0005);
  const double again = clock.Map(0.0, 110.0005);
  EXPECT_NEAR(again, 110.0005, 1e-9);
  EXPECT_NEAR(clock.Map(1 / 30.0, 110.0005 + 1 / 30.0 + 0.02), 110.0005 + 1 / 30.0, 1e-5);
  // A recording shorter than a second, played again: its frames still map after each other.
  DeviceClock short_take;
  double last = 0;
  for (int f = 0; f < 40; ++f) {
    const double read_s = 200.0 + f / 30.0 + 0.0005;
    const double mapped = short_take.Map((f % 10) / 30.0, read_s);
    EXPECT_GT(mapped, last) << "frame " << f;
    EXPECT_NEAR(mapped, read_s - 0.0005, 0.0006) << "frame " << f;
    last = mapped;
  }
}

TEST(Rgbd, TheSyntheticCameraRunsLiveOnItsOwn) {
  auto source = OpenRgbdSource(*ParseRgbdSpec("synthetic:3"));
  ASSERT_TRUE(source.ok()) << source.message();
  face::RgbdFrame frame;
  int valid = 0;
  for (int i = 0; i < 3; ++i) {
    bool end = true;
    ASSERT_TRUE((*source)->Next(&frame, &end).ok());
    EXPECT_FALSE(end);
    ASSERT_EQ(frame.depth.rows, 240);
    valid = cv::countNonZero(frame.depth);
  }
  EXPECT_GT(valid, 1000);  // The face fills part of the image.
}

// The simulated seated head (SeatedHeadMotion): its drift within its amplitude, turning about the
// pivot 9 cm behind the mouth, the expression's twist on top, deterministic for a seed.
TEST(SeatedHead, DriftsWithinItsAmplitudeAboutTheNeckAndMovesWithTheFace) {
  face::HeadFrame head;  // The head frame at the model's origin, turned: any frame will do.
  head.model_from_head.linear() =
      Eigen::AngleAxisf(0.3f, Eigen::Vector3f(0.2f, 1.0f, 0.1f).normalized()).toRotationMatrix();
  head.model_from_head.translation() = Eigen::Vector3f(0.01f, -0.02f, 0.03f);
  const std::array<float, kChannelCount> still{};
  std::array<float, kChannelCount> all{};
  all.fill(1.0f);
  SeatedHeadMotionOptions turn_only;
  turn_only.drift_mm = 0;
  const SeatedHeadMotion a(head, 3), b(head, 3), other(head, 4), turning(head, 3, turn_only);
  const Eigen::Vector3f pivot = head.model_from_head * Eigen::Vector3f(0.0f, 0.0f, -0.09f);
  const float kDeg = 3.14159265f / 180;
  float largest = 0, apart = 0;
  for (int k = 0; k <= 600; ++k) {
    const double t = k * 0.1;
    const Eigen::Isometry3f m = a.At(t, still);
    EXPECT_TRUE(m.isApprox(b.At(t, still))) << t;
    apart = std::max(apart, (m.translation() - other.At(t, still).translation()).norm());
    const float angle = Eigen::AngleAxisf(m.linear()).angle();
    largest = std::max(largest, angle);
    // Each axis within 1.5 degrees: the angle within sqrt(3) of that.
    EXPECT_LE(angle, std::sqrt(3.0f) * 1.5f * kDeg + 1e-6f) << t;
    // Without the translation drift, the pivot stays where it is.
    EXPECT_LT((turning.At(t, still) * pivot - pivot).norm(), 1e-6f) << t;
    // The rest of it: the pivot moves by the translation drift alone, 2 mm per axis of the head
    // frame at most.
    const Eigen::Vector3f drift = head.model_from_head.linear().transpose() * (m * pivot - pivot);
    EXPECT_LE(drift.cwiseAbs().maxCoeff(), 0.002f + 1e-6f) << t;
  }
  EXPECT_GT(largest, 0.3f * kDeg);  // It does move.
  EXPECT_GT(apart, 1e-4f);          // Another seed, another drift.
  // The expression's twist: at every channel's full weight, up to 0.8 degrees per axis each.
  const float moved =
      Eigen::AngleAxisf(a.At(1.0, all).linear() * a.At(1.0, still).linear().inverse()).angle();
  EXPECT_GT(moved, 0.1f * kDeg);
  EXPECT_LE(moved, std::sqrt(3.0f) * 28 * 0.8f * kDeg);
}

// The outside camera (enrol's) shows the head moving as SeatedHeadMotion moves it, at the scene's
// performance time and seeded as the camera: each frame's depth is what the rigging harness
// renders (enrol_rigging_measure.h: the same model, seed, time and weights), pixel for pixel; with
// still_head, the head at rest; the head-mounted camera never moves it.
TEST(Rgbd, TheOutsideCameraShowsTheSeatedHeadMovingUnlessHeldStill) {
  const std::uint64_t avatar = 7, seed = avatar * 1000003 + 11;  // As `render --seed` seeds.
  const face::FaceModel person =
      face::MakeAvatar(face::GenerateFaceModel(), avatar, /*transfer_expressions=*/true);
  std::array<float, kChannelCount> smile{};
  smile[*ChannelIndex("mouthSmileLeft")] = smile[*ChannelIndex("mouthSmileRight")] = 0.8f;
  const std::uint64_t times_us[] = {3'000'000, 17'250'000};
  // The harness's renders: a fresh camera per source (the noise is drawn frame by frame).
  auto reference = [&](bool outside, bool moving, std::vector<cv::Mat>* depth) {
    face::SyntheticCameraOptions options;
    options.seed = seed;
    if (outside) options = OutsideCameraOptions(seed);
    face::SyntheticCamera camera(person, options);
    const SeatedHeadMotion motion(camera.head_frame(), seed);
    face::RgbdFrame frame;
    for (const std::uint64_t t : times_us) {
      const Eigen::Isometry3f head =
          moving ? motion.At(static_cast<double>(t) * 1e-6, smile) : Eigen::Isometry3f::Identity();
      camera.Render(smile, head, 0.0, &frame);
      depth->push_back(frame.depth.clone());
    }
  };
  std::vector<cv::Mat> moving, still, fixed_to_head;
  reference(true, true, &moving);
  reference(true, false, &still);
  reference(false, false, &fixed_to_head);
  auto live = [&](bool outside, bool still_head, std::vector<cv::Mat>* depth) {
    const int port = FreeUdpPort();
    ASSERT_GT(port, 0);
    RgbdOpenOptions options;
    options.outside = outside;
    options.still_head = still_head;
    auto source = OpenRgbdSource(*ParseRgbdSpec("synthetic:" + std::to_string(avatar) +
                                                "@127.0.0.1:" + std::to_string(port)),
                                 options);
    ASSERT_TRUE(source.ok()) << source.message();
    auto sender = SceneSender::Open("127.0.0.1:" + std::to_string(port));
    ASSERT_TRUE(sender.ok()) << sender.message();
    for (const std::uint64_t t : times_us) {
      ASSERT_TRUE((*sender)->Send(t, smile, HeadPose{}).ok());
      face::RgbdFrame frame;
      bool end = true;
      ASSERT_TRUE((*source)->Next(&frame, &end).ok());
      ASSERT_FALSE(end);
      depth->push_back(frame.depth.clone());
    }
  };
  std::vector<cv::Mat> by_default, held, head_mounted;
  live(true, false, &by_default);
  live(true, true, &held);
  live(false, false, &head_mounted);
  ASSERT_EQ(by_default.size(), 2u);
  ASSERT_EQ(held.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const int valid = cv::countNonZero(by_default[i]);
    const int from_still = cv::countNonZero(moving[i] != still[i]);
    std::printf("t = %.2f s: %d depth pixels, %d of them moved by the seated head\n",
                static_cast<double>(times_us[i]) * 1e-6, valid, from_still);
    EXPECT_GT(valid, 5000);  // The face at 45 cm: about 6900 of 320x240.
    EXPECT_EQ(cv::countNonZero(by_default[i] != moving[i]), 0) << i;
    EXPECT_EQ(cv::countNonZero(held[i] != still[i]), 0) << i;
    EXPECT_GT(from_still, valid / 4) << i;  // The head did move (not a pixel or two).
  }
  // The two moments: the head elsewhere (its drift), the face the same.
  EXPECT_GT(cv::countNonZero(moving[0] != moving[1]), cv::countNonZero(by_default[0]) / 4);
  // The head-mounted camera rides on the head: at both moments the face where it always is.
  ASSERT_EQ(head_mounted.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i)
    EXPECT_EQ(cv::countNonZero(head_mounted[i] != fixed_to_head[i]), 0) << i;
}

TEST(Scene, RoundTripAndEveryMalformation) {
  SceneDatagram scene;
  scene.sequence = 0xdeadbeef;
  scene.time_us = 0x0102030405060708ull;
  for (int c = 0; c < kChannelCount; ++c) scene.weights[c] = c / 27.0f;
  scene.head.position_m = {0.1f, 1.6f, -0.2f};
  scene.head.rotation_wxyz = {0.0f, 0.6f, 0.0f, 0.8f};
  std::array<std::uint8_t, kSceneDatagramSize> bytes;
  EncodeScene(scene, bytes);
  // Little-endian on the wire, whatever the host.
  EXPECT_EQ(bytes[8], 0xef);
  EXPECT_EQ(bytes[11], 0xde);
  EXPECT_EQ(bytes[12], 0x08);
  SceneDatagram back;
  ASSERT_EQ(DecodeScene(bytes, &back), nullptr);
  EXPECT_EQ(back.sequence, scene.sequence);
  EXPECT_EQ(back.time_us, scene.time_us);
  EXPECT_EQ(back.weights, scene.weights);
  EXPECT_EQ(back.head.rotation_wxyz, scene.head.rotation_wxyz);

  auto broken = [&](int offset, std::uint8_t value) {
    auto b = bytes;
    b[offset] = value;
    SceneDatagram out;
    const char* why = DecodeScene(b, &out);
    return std::string(why ? why : "");
  };
  EXPECT_EQ(broken(0, 'X'), "bad magic");
  EXPECT_EQ(broken(4, 2), "bad version");
  EXPECT_EQ(broken(6, 1), "reserved bytes not 0");
  EXPECT_EQ(broken(20 + 3, 0x40), "weight outside [0, 1]");  // weight 0 becomes 2.0
  EXPECT_EQ(broken(20 + 3, 0x7f), "weight outside [0, 1]");  // NaN-ish / huge
  EXPECT_EQ(broken(144 + 3, 0x40), "head rotation not a unit quaternion");
  SceneDatagram out;
  EXPECT_STREQ(DecodeScene(std::span<const std::uint8_t>(bytes.data(), 159), &out), "wrong size");
  // Random buffers never decode (and never crash).
  std::mt19937_64 rng(3);
  int accepted = 0;
  for (int i = 0; i < 20000; ++i) {
    std::array<std::uint8_t, kSceneDatagramSize> r;
    for (auto& x : r) x = static_cast<std::uint8_t>(rng());
    if (i % 2 == 0) std::memcpy(r.data(), "FCSC\1\0\0\0", 8);  // Past the header, too.
    accepted += DecodeScene(r, &out) == nullptr ? 1 : 0;
  }
  EXPECT_EQ(accepted, 0);
}

TEST(Scene, OverLoopbackCountsGarbage) {
  auto receiver = SceneReceiver::Open("127.0.0.1", 0);
  ASSERT_TRUE(receiver.ok()) << receiver.message();
  auto sender = SceneSender::Open("127.0.0.1:" + std::to_string((*receiver)->port()));
  ASSERT_TRUE(sender.ok()) << sender.message();
  std::array<float, kChannelCount> w{};
  w[kFirstLowerChannel] = 0.75f;
  ASSERT_TRUE((*sender)->Send(123, w, HeadPose{}).ok());
  SceneDatagram got;
  ASSERT_TRUE((*receiver)->Receive(std::chrono::milliseconds(1000), &got));
  EXPECT_EQ(got.time_us, 123u);
  EXPECT_EQ(got.weights[kFirstLowerChannel], 0.75f);
  // A hostile datagram costs a counter, and the next valid one still gets through.
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons((*receiver)->port());
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const char junk[10] = "garbage!!";
  ASSERT_EQ(sendto(fd, junk, sizeof junk, 0, reinterpret_cast<sockaddr*>(&to), sizeof to), 10);
  close(fd);
  ASSERT_TRUE((*sender)->Send(124, w, HeadPose{}).ok());
  ASSERT_TRUE((*receiver)->Receive(std::chrono::milliseconds(1000), &got));
  EXPECT_EQ(got.time_us, 124u);
  EXPECT_EQ((*receiver)->malformed(), 1u);
  EXPECT_FALSE((*receiver)->Receive(std::chrono::milliseconds(20), &got));
  EXPECT_FALSE(SceneReceiver::Open("not-an-ip", 0).ok());
}

}  // namespace
}  // namespace facecast::capture::live
