// The live loop with real UDP strain, a camera replaying rendered frames and a recording publisher:
// published weights against the offline mapping formula, every health signal, the calibration's
// staleness, and no allocation per frame (counting allocator over every thread).
#include "facecast/capture/live/session.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "counting_allocator.h"
#include "facecast/bridge/udp.h"
#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/face/tracker.h"
#include "facecast/capture/strain/simulator.h"
#include "facecast/shared/clock.h"
#include "vrchat_forward.h"

namespace facecast::capture::live {
namespace {

using namespace std::chrono_literals;

// A camera at ~30 Hz replaying pre-rendered frames (copyTo into the caller's buffers: no
// allocation once they are sized), or failing every frame.
class ReplayCamera final : public face::RgbdSource {
 public:
  ReplayCamera(std::vector<face::RgbdFrame> frames, face::CameraIntrinsics k, bool broken)
      : frames_(std::move(frames)), k_(k), broken_(broken) {}
  const face::CameraIntrinsics& intrinsics() const override { return k_; }
  Status Next(face::RgbdFrame* frame, bool* end) override {
    *end = false;
    std::this_thread::sleep_for(33ms);
    if (broken_) return Status::Error("test camera: broken");
    const face::RgbdFrame& f = frames_[next_++ % frames_.size()];
    f.depth.copyTo(frame->depth);
    f.color.copyTo(frame->color);
    frame->time_s = NowSeconds();  // Taken now, as a live source stamps (sources.h).
    return Status::Ok();
  }

 private:
  std::vector<face::RgbdFrame> frames_;
  face::CameraIntrinsics k_;
  bool broken_;
  std::size_t next_ = 0;
};

class RecordingPublisher final : public FramePublisher {
 public:
  bool Publish(const Frame& frame, const MappedSample&) override {
    last_.Store(frame);
    count_.fetch_add(1);
    // As run's publisher does with --vrchat-out.
    if (VrchatForward* v = vrchat.load()) v->Offer(frame, client_clock_us());
    return true;
  }
  std::atomic<VrchatForward*> vrchat{nullptr};
  Frame last() const {
    Frame f;
    last_.Load(&f);
    return f;
  }
  long count() const { return count_.load(); }

 private:
  static std::uint64_t client_clock_us() {
    return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                          std::chrono::steady_clock::now().time_since_epoch())
                                          .count());
  }
  Seqlock<Frame> last_;
  std::atomic<long> count_{0};
};

// A head tracker the test drives: Receive hands out what Push queued.
class FakePose final : public PoseSource {
 public:
  bool Receive(std::chrono::milliseconds timeout, PoseSample* out) override {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (pending_.version() != taken_) {
        taken_ = pending_.Load(out);
        out->arrival = std::chrono::steady_clock::now();
        return true;
      }
      std::this_thread::sleep_for(1ms);
    }
    return false;
  }
  std::string Describe() const override { return "fake"; }
  void Push(const PoseSample& p) { pending_.Store(p); }

 private:
  Seqlock<PoseSample> pending_;
  std::uint64_t taken_ = 0;
};

struct World {
  strain::SimulatorOptions sim;
  strain::UserModel model;
  strain::Recording wearing1_sequence, wearing1_performance, wearing2_performance;
  face::PersonalFace face;
  std::vector<face::RgbdFrame> frames;
};

const World& TheWorld() {
  static const World* world = [] {
    auto* w = new World;
    strain::SimulatedHeadset training(w->sim);
    const auto perf = training.Record(strain::FreePerformance(40, 100, 11), 1);
    const auto seq = training.Record(strain::ExpressionSequence(100, 12), 2);
    auto trained = strain::TrainUserModel(perf, seq, strain::TrainOptions{});
    EXPECT_TRUE(trained.ok()) << trained.message();
    w->model = trained->model;
    strain::SimulatorOptions o1 = w->sim, o2 = w->sim;
    o1.wearing = 1;
    o2.wearing = 2;
    w->wearing1_sequence =
        strain::SimulatedHeadset(o1).Record(strain::ExpressionSequence(100, 21), 2);
    w->wearing1_performance =
        strain::SimulatedHeadset(o1).Record(strain::FreePerformance(10, 100, 22), 3);
    w->wearing2_performance =
        strain::SimulatedHeadset(o2).Record(strain::FreePerformance(10, 100, 32), 3);
    w->face.model = face::GenerateFaceModel();
    w->face.camera_from_model = face::NominalCameraFromModel(w->face.model);
    face::SyntheticCamera camera(w->face.model, face::SyntheticCameraOptions{});
    const auto weights = face::RandomPerformance(5, 12, 30);
    for (const auto& x : weights) {
      face::RgbdFrame f;
      camera.Render(x, Eigen::Isometry3f::Identity(), 0, &f);
      w->frames.push_back(f);
    }
    return w;
  }();
  return *world;
}

struct Running {
  std::unique_ptr<LiveSession> session;
  std::unique_ptr<strain::StrainSender> sender;
  RecordingPublisher publisher;
};

void Start(Running* r, bool broken_camera, std::optional<strain::WearingCalibration> calibration,
           bool with_lips = false, std::unique_ptr<PoseSource> pose = nullptr) {
  const World& w = TheWorld();
  LiveInputs in;
  in.pose = std::move(pose);
  if (with_lips) {
    const char* source = std::getenv("FACECAST_SOURCE_DIR");
    ASSERT_NE(source, nullptr) << "FACECAST_SOURCE_DIR not set";
    auto lips =
        face::LipRegressor::Load(std::filesystem::path(source) / "assets/face/facecast_lips.sdm");
    ASSERT_TRUE(lips.ok()) << lips.message();
    in.lips = std::move(*lips);
  }
  in.model = w.model;
  in.calibration = calibration;
  strain::StrainSourceSpec spec;
  spec.host = "127.0.0.1";  // Port 0: an ephemeral one, named in the description.
  auto source = strain::OpenStrainInput(spec, w.model.normalisation.bridge);
  ASSERT_TRUE(source.ok()) << source.message();
  const std::string where = (*source)->description();
  in.strain = std::move(*source);
  in.rgbd = std::make_unique<ReplayCamera>(w.frames, face::CameraIntrinsics{}, broken_camera);
  in.face = w.face;
  in.publisher = &r->publisher;
  LiveOptions options;
  options.quiet = true;
  options.publish_rate_hz = 200;
  auto session = LiveSession::Start(std::move(in), options);
  ASSERT_TRUE(session.ok()) << session.message();
  r->session = std::move(*session);
  auto sender = strain::StrainSender::Open(where.substr(6), w.model.normalisation.bridge);
  ASSERT_TRUE(sender.ok()) << sender.message();
  r->sender = std::move(*sender);
}

// Sends `volts` and waits until the loop has mapped it.
MappedSample SendAndWait(Running* r, std::uint64_t time_us, const strain::GaugeVector& volts) {
  EXPECT_TRUE(r->sender->Send(time_us, volts).ok());
  const auto end = std::chrono::steady_clock::now() + 2s;
  MappedSample m;
  while (std::chrono::steady_clock::now() < end) {
    m = r->session->Latest();
    if (m.device_time_us == time_us) return m;
    std::this_thread::sleep_for(1ms);
  }
  ADD_FAILURE() << "sample at " << time_us << " us never mapped";
  return m;
}

TEST(LiveSession, MapsEachSampleByTheOfflineFormulaAndFlagsHealth) {
  Running r;
  Start(&r, /*broken_camera=*/true, std::nullopt);
  if (HasFatalFailure()) return;
  const World& w = TheWorld();
  const strain::OnlineMapper offline(w.model);
  for (int i = 0; i < 20; ++i) {
    const strain::GaugeVector& v = w.wearing1_performance.volts[i * 37];
    const MappedSample m = SendAndWait(&r, 1000 + i, v);
    strain::FaceVector want;
    offline.Map(v, strain::LowerVector::Zero(), &want);  // No camera frame: b = 0.
    for (int c = 0; c < kChannelCount; ++c) ASSERT_NEAR(m.weights[c], want[c], 1e-6) << c;
    EXPECT_TRUE(m.flags & kLowerFaceLost);
    EXPECT_FALSE(m.flags & kUpperFaceNoContact);
    EXPECT_TRUE(m.flags & kLipsNotFound);  // No regressor given.
    EXPECT_FLOAT_EQ(m.upper_confidence, 1.0f);
    EXPECT_FLOAT_EQ(m.calibration_factor, 0.6f);  // No calibration.
  }
  // A gauge on the rail.
  strain::GaugeVector railed = w.wearing1_performance.volts[0];
  railed[3] = w.model.normalisation.bridge.full_scale_v();
  MappedSample m = SendAndWait(&r, 5000, railed);
  EXPECT_TRUE(m.flags & kUpperFaceNoContact);
  EXPECT_FLOAT_EQ(m.upper_confidence, 7.0f / 8.0f);
  // Published frames: no pose -> identity and kHeadPoseLost; lower face lost -> confidence 0.
  std::this_thread::sleep_for(30ms);
  Frame f = r.publisher.last();
  EXPECT_TRUE(f.flags & kHeadPoseLost);
  EXPECT_TRUE(f.flags & kUpperFaceNoContact);
  EXPECT_EQ(f.head.rotation_wxyz[0], 1.0f);
  EXPECT_EQ(f.confidence, 0.0f);
  // The stream stops: the upper face is unknown after the strain timeout.
  m = SendAndWait(&r, 6000, w.wearing1_performance.volts[1]);
  EXPECT_FALSE(m.flags & kUpperFaceNoContact);
  std::this_thread::sleep_for(400ms);
  EXPECT_TRUE(r.session->Latest().flags & kUpperFaceNoContact);
  EXPECT_TRUE(r.session->Stop().ok());
  EXPECT_GT(r.session->Summary().camera_errors, 5u);
}

TEST(LiveSession, TracksTheCameraAndAllocatesNothingPerFrame) {
  // run --vrchat-out's forwarding on the publish thread too, to a real UDP receiver (made first:
  // it outlives the session's threads).
  auto osc_receiver = bridge::UdpSocket::Listen("127.0.0.1:0");
  ASSERT_TRUE(osc_receiver.ok()) << osc_receiver.message();
  auto vrchat = VrchatForward::Open("127.0.0.1:" + std::to_string((*osc_receiver)->port()));
  ASSERT_TRUE(vrchat.ok()) << vrchat.message();
  Running r;
  r.publisher.vrchat.store(vrchat->get());
  Start(&r, /*broken_camera=*/false, std::nullopt, /*with_lips=*/true);
  if (HasFatalFailure()) return;
  const World& w = TheWorld();
  std::atomic<bool> stop{false};
  std::thread sender([&] {
    for (std::size_t i = 0; !stop.load(); ++i) {
      (void)r.sender->Send(i * 10000,
                           w.wearing1_performance.volts[i % w.wearing1_performance.size()]);
      std::this_thread::sleep_for(10ms);
    }
  });
  std::this_thread::sleep_for(1500ms);  // Warm-up: pose lock, first frames, buffers sized.
  const long published_before = r.publisher.count();
  const auto mapped_before = r.session->Latest().strain_sequence;
  const std::uint64_t vrchat_sends_before = (*vrchat)->sends();
  const long before = facecast::testing::AllocationCount();
  std::this_thread::sleep_for(1000ms);
  char note[160];
  const std::size_t note_length = (*vrchat)->StatusNote(note);  // As the status line does.
  const long allocations = facecast::testing::AllocationCount() - before;
  const std::uint64_t vrchat_sends = (*vrchat)->sends() - vrchat_sends_before;
  const auto mapped_after = r.session->Latest().strain_sequence;
  const long published = r.publisher.count() - published_before;
  stop = true;
  sender.join();
  EXPECT_EQ(allocations, 0);
  // 20 updates a second whatever the publishing rate (200 Hz here), and they reached the socket.
  EXPECT_GE(vrchat_sends, 17u);
  EXPECT_LE(vrchat_sends, 22u);
  EXPECT_GT((*vrchat)->messages(), 0u);
  EXPECT_NE(std::string(note, note_length).find(" OSC messages"), std::string::npos) << note;
  std::array<std::uint8_t, 512> datagram{};
  int received = 0;
  while ((*osc_receiver)->Receive(datagram, 0) > 0) ++received;
  EXPECT_GT(received, 0);
  EXPECT_GT(mapped_after - mapped_before, 50u);  // ~100 Hz strain went through.
  EXPECT_GT(published, 100);                     // ~200 Hz publishing went through.
  const TrackerState t = r.session->LatestTracking();
  EXPECT_TRUE(t.ok);
  EXPECT_GT(t.confidence, 0.2);
  const MappedSample m = r.session->Latest();
  EXPECT_FALSE(m.flags & kLowerFaceLost);
  EXPECT_TRUE(t.lips_found) << "landmark RMS " << t.landmark_rms_px << " px";
  EXPECT_FALSE(m.flags & kLipsNotFound);
  const Frame f = r.publisher.last();
  EXPECT_LE(f.confidence, 0.6f + 1e-6f);  // Uncalibrated.
  EXPECT_GT(f.confidence, 0.1f);
  // The b the mapping used is the tracker's.
  strain::LowerVector b;
  for (int i = 0; i < kLowerChannelCount; ++i) b[i] = t.b[i];
  EXPECT_GT(b.norm(), 0.0);
  EXPECT_TRUE(r.session->Stop().ok());
  EXPECT_GT(r.session->Summary().camera_frames, 30u);
}

TEST(LiveSession, TheHeadPoseGoesIntoTheFramesAndItsLossIsFlagged) {
  Running r;
  auto owned = std::make_unique<FakePose>();
  FakePose* pose = owned.get();
  Start(&r, /*broken_camera=*/true, std::nullopt, false, std::move(owned));
  if (HasFatalFailure()) return;
  (void)SendAndWait(&r, 100, TheWorld().wearing1_performance.volts[0]);
  PoseSample p;
  p.pose.position_m = {0.1f, 1.5f, -0.2f};
  p.pose.rotation_wxyz = {0.8f, 0.0f, 0.6f, 0.0f};
  pose->Push(p);
  std::this_thread::sleep_for(100ms);
  Frame f = r.publisher.last();
  EXPECT_FALSE(f.flags & kHeadPoseLost);
  EXPECT_EQ(f.head.position_m, p.pose.position_m);
  EXPECT_EQ(f.head.rotation_wxyz, p.pose.rotation_wxyz);
  // The tracker loses the head: flagged at once, the last tracked pose held.
  PoseSample lost;
  lost.tracked = false;
  lost.pose.position_m = {9.0f, 9.0f, 9.0f};
  pose->Push(lost);
  std::this_thread::sleep_for(100ms);
  f = r.publisher.last();
  EXPECT_TRUE(f.flags & kHeadPoseLost);
  EXPECT_EQ(f.head.position_m, p.pose.position_m);
  // Tracked again, then silence: flagged after the pose timeout.
  pose->Push(p);
  std::this_thread::sleep_for(100ms);
  EXPECT_FALSE(r.publisher.last().flags & kHeadPoseLost);
  std::this_thread::sleep_for(700ms);
  EXPECT_TRUE(r.publisher.last().flags & kHeadPoseLost);
  EXPECT_TRUE(r.session->Stop().ok());
  EXPECT_EQ(r.session->Summary().pose_samples, 3u);
}

TEST(LiveSession, ACalibrationOfAnotherWearingGoesStale) {
  const World& w = TheWorld();
  auto fitted =
      strain::CalibrateWearing(w.model, w.wearing1_sequence, strain::CalibrationOptions{});
  ASSERT_TRUE(fitted.ok()) << fitted.message();
  auto stream = [&](const strain::Recording& rec) {
    Running r;
    Start(&r, /*broken_camera=*/true, fitted->calibration);
    if (::testing::Test::HasFatalFailure()) return MappedSample{};
    MappedSample m;
    for (std::size_t i = 0; i < 700; ++i) {
      EXPECT_TRUE(r.sender->Send(i * 10000, rec.volts[i]).ok());
      if (i % 8 == 0) std::this_thread::sleep_for(1ms);
    }
    m = SendAndWait(&r, 700 * 10000, rec.volts[700]);
    return m;
  };
  const MappedSample same = stream(w.wearing1_performance);
  const MappedSample other = stream(w.wearing2_performance);
  std::printf(
      "log-likelihood: calibrated wearing %.1f, another wearing %.1f (reference margin %.0f)\n",
      same.log_likelihood, other.log_likelihood, HealthOptions{}.stale_margin);
  EXPECT_FALSE(same.calibration_stale);
  EXPECT_FLOAT_EQ(same.calibration_factor, 1.0f);
  EXPECT_TRUE(other.calibration_stale);
  EXPECT_FLOAT_EQ(other.calibration_factor, 0.6f);
  EXPECT_LT(other.log_likelihood, same.log_likelihood);
}

}  // namespace
}  // namespace facecast::capture::live
