#include "facecast/capture/live/sources.h"

#include <atomic>
#include <charconv>
#include <thread>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/live/scene.h"

namespace facecast::capture::live {
namespace {

std::atomic<SerialStrainFactory> g_serial{nullptr};
std::atomic<OpenNi2Factory> g_openni2{nullptr};
std::atomic<PoseSourceFactory> g_pose_source{nullptr};
std::atomic<PoseSinkFactory> g_pose_sink{nullptr};

bool StartsWith(const std::string& text, std::string_view prefix) {
  return text.compare(0, prefix.size(), prefix) == 0;
}

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

class UdpStrainSource final : public StrainSource {
 public:
  UdpStrainSource(std::unique_ptr<strain::StrainReceiver> receiver, std::string host)
      : receiver_(std::move(receiver)), host_(std::move(host)) {}
  bool Receive(std::chrono::milliseconds timeout, strain::StrainSample* out) override {
    return receiver_->Receive(timeout, out);
  }
  StrainSourceStats stats() const override {
    const strain::ReceiverStats& s = receiver_->stats();
    return {s.delivered, s.malformed, s.lost, s.reordered, s.duplicates};
  }
  std::string Describe() const override {
    return "udp://" + host_ + ":" + std::to_string(receiver_->port());
  }

 private:
  std::unique_ptr<strain::StrainReceiver> receiver_;
  std::string host_;
};

// A recorded sequence folder played at its timestamps (frames that fail to read are reported by
// the caller and skipped, as `track` does).
class RealTimeSequence final : public face::RgbdSource {
 public:
  RealTimeSequence(std::unique_ptr<face::SequenceReader> reader, bool loop)
      : reader_(std::move(reader)), loop_(loop) {}
  const face::CameraIntrinsics& intrinsics() const override { return reader_->intrinsics(); }
  Status Next(face::RgbdFrame* frame, bool* end) override {
    *end = false;
    if (next_ >= reader_->frame_count()) {
      if (!loop_ || reader_->frame_count() == 0) {
        *end = true;
        return Status::Ok();
      }
      next_ = 0;
      started_ = false;
    }
    const double t = reader_->time_s(next_) - reader_->time_s(0);
    if (!started_) {
      start_ = std::chrono::steady_clock::now();
      started_ = true;
    }
    std::this_thread::sleep_until(start_ +
                                  std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                      std::chrono::duration<double>(t)));
    const int index = next_++;
    Status s = reader_->Read(index, frame);
    frame->time_s = SteadySeconds();
    return s;
  }

 private:
  std::unique_ptr<face::SequenceReader> reader_;
  bool loop_;
  int next_ = 0;
  bool started_ = false;
  std::chrono::steady_clock::time_point start_;
};

// The synthetic camera, live: avatar SEED rendered either from the scene stream of
// `simulate --live` (what that simulated person does now) or, without one, from its own random
// performance at a fixed rate.
class SyntheticLive final : public face::RgbdSource {
 public:
  SyntheticLive(const RgbdSpec& spec, double fps, std::unique_ptr<SceneReceiver> scene)
      : scene_(std::move(scene)), period_(1.0 / fps) {
    face::FaceModel person =
        face::MakeAvatar(face::GenerateFaceModel(), spec.seed, /*transfer_expressions=*/true);
    face::SyntheticCameraOptions options;
    options.seed = spec.seed * 1000003 + 11;  // As `render --seed` does.
    camera_ = std::make_unique<face::SyntheticCamera>(person, options);
    if (!scene_) performance_ = face::RandomPerformance(spec.seed, static_cast<int>(30 * fps), fps);
  }
  const face::CameraIntrinsics& intrinsics() const override { return camera_->intrinsics(); }
  Status Next(face::RgbdFrame* frame, bool* end) override {
    *end = false;
    std::array<float, kChannelCount> weights{};
    if (scene_) {
      SceneDatagram scene;
      if (!scene_->Receive(std::chrono::milliseconds(200), &scene)) {
        return Status::Error("synthetic camera: no scene datagram for 200 ms on port " +
                             std::to_string(scene_->port()) +
                             " (is `facecast-capture simulate --live` sending to it?)");
      }
      // Only the newest matters: a camera shows what is there now.
      while (scene_->Receive(std::chrono::milliseconds(0), &scene)) {
      }
      weights = scene.weights;
    } else {
      if (!started_) {
        start_ = std::chrono::steady_clock::now();
        started_ = true;
      }
      std::this_thread::sleep_until(start_ +
                                    std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                        period_ * static_cast<double>(frame_)));
      weights = performance_[frame_ % performance_.size()];
      ++frame_;
    }
    // The camera is fixed to the head: head motion does not move the face in the image.
    camera_->Render(weights, Eigen::Isometry3f::Identity(), SteadySeconds(), frame);
    return Status::Ok();
  }

 private:
  std::unique_ptr<SceneReceiver> scene_;
  std::unique_ptr<face::SyntheticCamera> camera_;
  std::vector<std::array<float, kChannelCount>> performance_;
  std::chrono::duration<double> period_;
  bool started_ = false;
  std::uint64_t frame_ = 0;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace

Result<StrainSpec> ParseStrainSpec(const std::string& text) {
  StrainSpec spec;
  if (StartsWith(text, "udp://")) {
    spec.kind = StrainSpec::Kind::kUdp;
    if (Status s = strain::ParseEndpoint(text.substr(6), &spec.host, &spec.port); !s.ok()) {
      // Port 0 (ephemeral) is allowed here: tests and the simulator learn it from the log line.
      const std::size_t colon = text.rfind(':');
      if (text.substr(colon + 1) != "0") {
        return Status::Error("--strain " + text + ": " + s.message());
      }
      spec.host = text.substr(6, colon - 6);
      spec.port = 0;
    }
    return spec;
  }
  if (StartsWith(text, "serial:")) {
    spec.kind = StrainSpec::Kind::kSerial;
    std::string rest = text.substr(7);
    const std::size_t at = rest.rfind('@');
    if (at != std::string::npos) {
      const std::string baud = rest.substr(at + 1);
      int value = 0;
      auto [end, ec] = std::from_chars(baud.data(), baud.data() + baud.size(), value);
      if (ec != std::errc() || end != baud.data() + baud.size() || value <= 0) {
        return Status::Error("--strain " + text + ": expected a baud rate after '@', got '" + baud +
                             "'");
      }
      spec.baud = value;
      rest = rest.substr(0, at);
    }
    if (rest.empty()) return Status::Error("--strain " + text + ": expected serial:DEVICE[@BAUD]");
    spec.device = rest;
    return spec;
  }
  return Status::Error("--strain '" + text +
                       "': expected udp://HOST:PORT or serial:DEVICE[@BAUD] (e.g. "
                       "serial:/dev/ttyACM0@115200)");
}

void RegisterSerialStrainFactory(SerialStrainFactory factory) { g_serial.store(factory); }

Result<std::unique_ptr<StrainSource>> OpenStrainSource(const StrainSpec& spec,
                                                       const strain::BridgeConfig& bridge) {
  if (spec.kind == StrainSpec::Kind::kSerial) {
    SerialStrainFactory factory = g_serial.load();
    if (factory == nullptr) {
      return Status::Error("--strain serial:" + spec.device +
                           ": serial: not built yet (this build has no serial board reader; use "
                           "udp://HOST:PORT)");
    }
    return factory(spec, bridge);
  }
  strain::ReceiverOptions options;
  options.address = spec.host;
  options.port = spec.port;
  options.bridge = bridge;
  auto receiver = strain::StrainReceiver::Open(options);
  if (!receiver.ok())
    return Status::Error("--strain udp://" + spec.host + ":" + std::to_string(spec.port) + ": " +
                         receiver.message());
  return std::unique_ptr<StrainSource>(
      std::make_unique<UdpStrainSource>(std::move(*receiver), spec.host));
}

Result<RgbdSpec> ParseRgbdSpec(const std::string& text) {
  RgbdSpec spec;
  if (text == "openni2" || StartsWith(text, "openni2:")) {
    spec.kind = RgbdSpec::Kind::kOpenNi2;
    spec.uri = text.size() > 8 ? text.substr(8) : "";
    return spec;
  }
  if (StartsWith(text, "sequence:")) {
    spec.kind = RgbdSpec::Kind::kSequence;
    spec.dir = text.substr(9);
    if (spec.dir.empty()) return Status::Error("--rgbd sequence:DIR: the folder is missing");
    return spec;
  }
  if (text == "synthetic" || StartsWith(text, "synthetic:")) {
    spec.kind = RgbdSpec::Kind::kSynthetic;
    if (text.size() <= 10) return spec;
    std::string rest = text.substr(10);
    const std::size_t at = rest.find('@');
    std::string seed = rest.substr(0, at);
    std::uint64_t value = 0;
    auto [end, ec] = std::from_chars(seed.data(), seed.data() + seed.size(), value);
    if (ec != std::errc() || end != seed.data() + seed.size()) {
      return Status::Error("--rgbd " + text + ": expected synthetic[:SEED[@HOST:PORT]], SEED a " +
                           "non-negative integer, got '" + seed + "'");
    }
    spec.seed = value;
    if (at != std::string::npos) {
      const std::string endpoint = rest.substr(at + 1);
      if (Status s = strain::ParseEndpoint(endpoint, &spec.scene_host, &spec.scene_port); !s.ok())
        return Status::Error("--rgbd " + text + ": the scene stream: " + s.message());
    }
    return spec;
  }
  return Status::Error("--rgbd '" + text +
                       "': expected openni2[:URI], sequence:DIR or synthetic[:SEED[@HOST:PORT]]");
}

void RegisterOpenNi2Factory(OpenNi2Factory factory) { g_openni2.store(factory); }

Result<std::unique_ptr<face::RgbdSource>> OpenRgbdSource(const RgbdSpec& spec,
                                                         const RgbdOpenOptions& options) {
  switch (spec.kind) {
    case RgbdSpec::Kind::kOpenNi2: {
      OpenNi2Factory factory = g_openni2.load();
      if (factory == nullptr) {
        return Status::Error(
            "--rgbd openni2: not built yet (this build has no OpenNI2 camera source; use "
            "sequence:DIR or synthetic[:SEED])");
      }
      auto camera = factory(spec.uri);
      if (!camera.ok())
        return Status::Error("--rgbd openni2" + (spec.uri.empty() ? "" : ":" + spec.uri) + ": " +
                             camera.message());
      return camera;
    }
    case RgbdSpec::Kind::kSequence: {
      auto reader = face::SequenceReader::Open(spec.dir);
      if (!reader.ok())
        return Status::Error("--rgbd sequence:" + spec.dir + ": " + reader.message());
      return std::unique_ptr<face::RgbdSource>(
          std::make_unique<RealTimeSequence>(std::move(*reader), options.loop_sequence));
    }
    case RgbdSpec::Kind::kSynthetic: {
      std::unique_ptr<SceneReceiver> scene;
      if (!spec.scene_host.empty()) {
        auto opened = SceneReceiver::Open(spec.scene_host, spec.scene_port);
        if (!opened.ok()) return opened.status();
        scene = std::move(*opened);
      }
      return std::unique_ptr<face::RgbdSource>(
          std::make_unique<SyntheticLive>(spec, options.synthetic_fps, std::move(scene)));
    }
  }
  return Status::Error("--rgbd: unknown source");
}

void RegisterPoseFactories(PoseSourceFactory source, PoseSinkFactory sink) {
  g_pose_source.store(source);
  g_pose_sink.store(sink);
}

Result<std::unique_ptr<PoseSource>> OpenPoseSource(const std::string& endpoint) {
  PoseSourceFactory factory = g_pose_source.load();
  if (factory == nullptr) {
    return Status::Error("--pose " + endpoint +
                         ": not built yet (this build has no head pose datagram reader)");
  }
  return factory(endpoint);
}

Result<std::unique_ptr<PoseSink>> OpenPoseSink(const std::string& endpoint) {
  PoseSinkFactory factory = g_pose_sink.load();
  if (factory == nullptr) {
    return Status::Error("--pose " + endpoint +
                         ": not built yet (this build has no head pose datagram writer)");
  }
  return factory(endpoint);
}

}  // namespace facecast::capture::live
