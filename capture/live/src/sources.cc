#include "facecast/capture/live/sources.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <optional>
#include <random>
#include <thread>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/openni2_source.h"
#include "facecast/capture/face/synthetic_camera.h"
#include "facecast/capture/live/scene.h"
#include "facecast/capture/pose/receiver.h"
#include "facecast/capture/strain/acquisition.h"
#include "facecast/shared/clock.h"
#include "facecast/shared/endpoint.h"

namespace facecast::capture::live {
namespace {

bool StartsWith(const std::string& text, std::string_view prefix) {
  return text.compare(0, prefix.size(), prefix) == 0;
}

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
    const auto due = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                  std::chrono::duration<double>(t));
    std::this_thread::sleep_until(due);
    const int index = next_++;
    Status s = reader_->Read(index, frame);
    // Played back, a frame is taken when it falls due; reading and decoding it take time after.
    frame->time_s = std::chrono::duration<double>(due.time_since_epoch()).count();
    return s;
  }

 private:
  std::unique_ptr<face::SequenceReader> reader_;
  bool loop_;
  int next_ = 0;
  bool started_ = false;
  std::chrono::steady_clock::time_point start_;
};

// A live OpenNI2 camera (or .oni recording) with its device timestamps on the steady clock.
class SteadyStampedCamera final : public face::RgbdSource {
 public:
  explicit SteadyStampedCamera(std::unique_ptr<face::RgbdSource> device)
      : device_(std::move(device)) {}
  const face::CameraIntrinsics& intrinsics() const override { return device_->intrinsics(); }
  Status Next(face::RgbdFrame* frame, bool* end) override {
    Status s = device_->Next(frame, end);
    if (s.ok() && !*end) frame->time_s = clock_.Map(frame->time_s, NowSeconds());
    return s;
  }

 private:
  std::unique_ptr<face::RgbdSource> device_;
  DeviceClock clock_;
};

// Who the synthetic camera shows: avatar SEED (the generated face with its transferred
// expressions), or a glTF head's own mesh, targets and texture.
struct SyntheticSubject {
  face::FaceModel model;
  cv::Mat texture;  // Empty: the model's vertex colours.
};

Result<SyntheticSubject> LoadSyntheticSubject(const RgbdSpec& spec) {
  SyntheticSubject subject;
  if (spec.head.empty()) {
    subject.model =
        face::MakeAvatar(face::GenerateFaceModel(), spec.seed, /*transfer_expressions=*/true);
    return subject;
  }
  const std::string what = "--rgbd synthetic:" + spec.head.string() + ": ";
  std::error_code ec;
  if (!std::filesystem::is_regular_file(spec.head, ec))
    return Status::Error(what +
                         "no such file (give the path of a .glb/.gltf head with ARKit-named "
                         "morph targets, e.g. a Face Cap export)");
  Result<face::GltfHead> head = face::LoadGltfHead(spec.head);
  if (!head.ok()) return Status::Error(what + head.message());
  int lower = 0;
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) lower += head->model.has_expression[c];
  if (lower == 0) {
    return Status::Error(what +
                         "none of its morph targets is a lower-face ARKit channel (jawOpen, "
                         "mouth*): the camera would show a mouth that never moves");
  }
  subject.model = std::move(head->model);
  subject.texture = std::move(head->texture);
  return subject;
}

// The synthetic camera, live: the subject rendered either from the scene stream of
// `simulate --live` (what that simulated person does now) or, without one, from its own random
// performance at a fixed rate.
class SyntheticLive final : public face::RgbdSource {
 public:
  SyntheticLive(const RgbdSpec& spec, const SyntheticSubject& subject, double fps,
                const RgbdOpenOptions& open, std::unique_ptr<SceneReceiver> scene)
      : scene_(std::move(scene)), period_(1.0 / fps) {
    const std::uint64_t seed = spec.seed * 1000003 + 11;  // As `render --seed` does.
    face::SyntheticCameraOptions options;
    if (open.outside) {
      options = OutsideCameraOptions(seed);
    } else if (!spec.head.empty()) {
      options = HeadMountedHeadOptions(seed);
    }
    options.seed = seed;
    camera_ = std::make_unique<face::SyntheticCamera>(subject.model, options);
    if (!subject.texture.empty()) camera_->SetTexture(subject.texture);
    // In front of the outside camera the head moves (sources.h); the same model and seed as the
    // enrolment-rigging tests render with (tests/capture_live/enrol_rigging_measure.h).
    if (open.outside && !open.still_head) motion_.emplace(camera_->head_frame(), seed);
    if (!scene_) performance_ = face::RandomPerformance(spec.seed, static_cast<int>(30 * fps), fps);
  }
  const face::CameraIntrinsics& intrinsics() const override { return camera_->intrinsics(); }
  Status Next(face::RgbdFrame* frame, bool* end) override {
    *end = false;
    std::array<float, kChannelCount> weights{};
    double exposure_s = 0;     // When the face was as rendered: the frame's stamp.
    double performance_s = 0;  // The same moment on the performance's clock: the head's motion.
    if (scene_) {
      SceneDatagram scene;
      std::int64_t arrival_ns = 0;
      if (!scene_->Receive(std::chrono::milliseconds(200), &scene, &arrival_ns)) {
        return Status::Error("synthetic camera: no scene datagram for 200 ms on port " +
                             std::to_string(scene_->port()) +
                             " (is `facecast-capture simulate --live` sending to it?)");
      }
      // Only the newest matters: a camera shows what is there now.
      while (scene_->Receive(std::chrono::milliseconds(0), &scene, &arrival_ns)) {
      }
      weights = scene.weights;
      exposure_s = static_cast<double>(arrival_ns) * 1e-9;
      performance_s = static_cast<double>(scene.time_us) * 1e-6;
    } else {
      if (!started_) {
        start_ = std::chrono::steady_clock::now();
        started_ = true;
      }
      auto due = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                              period_ * static_cast<double>(frame_));
      const auto now = std::chrono::steady_clock::now();
      if (now > due + period_) {
        // Read late (a caller busy elsewhere): as a camera does, the newest frame taken, not the
        // ones missed, so the stamps and the performance keep up with the clock.
        frame_ = static_cast<std::uint64_t>((now - start_) / period_);
        due = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                           period_ * static_cast<double>(frame_));
      }
      std::this_thread::sleep_until(due);
      weights = performance_[frame_ % performance_.size()];
      performance_s = period_.count() * static_cast<double>(frame_);
      ++frame_;
      exposure_s = std::chrono::duration<double>(due.time_since_epoch()).count();
    }
    // A head-mounted camera is fixed to the head: head motion does not move the face in its image.
    const Eigen::Isometry3f head =
        motion_ ? motion_->At(performance_s, weights) : Eigen::Isometry3f::Identity();
    camera_->Render(weights, head, exposure_s, frame);
    return Status::Ok();
  }

 private:
  std::unique_ptr<SceneReceiver> scene_;
  std::unique_ptr<face::SyntheticCamera> camera_;
  std::optional<SeatedHeadMotion> motion_;  // Outside, unless the head is held still.
  std::vector<std::array<float, kChannelCount>> performance_;
  std::chrono::duration<double> period_;
  bool started_ = false;
  std::uint64_t frame_ = 0;
  std::chrono::steady_clock::time_point start_;
};

// The head pose datagram (capture/pose) as the loop's PoseSource / the simulator's PoseSink.
class UdpPoseSource final : public PoseSource {
 public:
  UdpPoseSource(std::unique_ptr<pose::PoseReceiver> receiver, std::string what)
      : receiver_(std::move(receiver)), what_(std::move(what)) {}
  bool Receive(std::chrono::milliseconds timeout, PoseSample* out) override {
    pose::PoseSample sample;
    if (!receiver_->Receive(timeout, &sample)) return false;
    out->tracked = sample.pose.tracked;
    out->time_us = sample.pose.time_us;
    out->arrival = sample.arrival;
    const auto& p = sample.pose.position;
    const auto& q = sample.pose.orientation;
    out->pose.position_m = {p.x(), p.y(), p.z()};
    out->pose.rotation_wxyz = {q.w(), q.x(), q.y(), q.z()};
    return true;
  }
  std::string Describe() const override { return what_; }

 private:
  std::unique_ptr<pose::PoseReceiver> receiver_;
  std::string what_;
};

class UdpPoseSink final : public PoseSink {
 public:
  explicit UdpPoseSink(std::unique_ptr<pose::PoseSender> sender) : sender_(std::move(sender)) {}
  Status Send(std::uint64_t time_us, const HeadPose& head) override {
    pose::PoseDatagram d;
    d.time_us = time_us;
    d.tracked = true;
    d.position = Eigen::Vector3f(head.position_m[0], head.position_m[1], head.position_m[2]);
    d.orientation = Eigen::Quaternionf(head.rotation_wxyz[0], head.rotation_wxyz[1],
                                       head.rotation_wxyz[2], head.rotation_wxyz[3]);
    return sender_->Send(d);
  }

 private:
  std::unique_ptr<pose::PoseSender> sender_;
};

bool IsGltfPath(const std::string& text) {
  std::string ext = std::filesystem::path(text).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".glb" || ext == ".gltf";
}

}  // namespace

face::SyntheticCameraOptions HeadMountedHeadOptions(std::uint64_t seed) {
  face::SyntheticCameraOptions o;  // `render --avatar`'s defaults.
  o.hmd = true;
  o.seat_mm = 3.0;
  o.seat_deg = 3.0;
  o.seed = seed;
  return o;
}

std::string SyntheticPerson(const RgbdSpec& spec) {
  return spec.head.empty() ? "avatar " + std::to_string(spec.seed) : spec.head.string();
}

face::SyntheticCameraOptions OutsideCameraOptions(std::uint64_t seed) {
  face::SyntheticCameraOptions o;
  o.intrinsics.width = 320;
  o.intrinsics.height = 240;
  o.intrinsics.fx = o.intrinsics.fy = 285.0;
  o.intrinsics.cx = 159.5;
  o.intrinsics.cy = 119.5;
  o.distance_m = kOutsideCameraDistanceM;
  const double at = kOutsideCameraDistanceM / 0.15;
  o.depth_noise_mm = 1.0 / (at * at);  // 1 mm at 45 cm (the option is the noise at 15 cm).
  o.hmd = false;
  o.seat_mm = 5.0;
  o.seat_deg = 3.0;
  o.seed = seed;
  return o;
}

SeatedHeadMotion::SeatedHeadMotion(const face::HeadFrame& head, std::uint64_t seed,
                                   const SeatedHeadMotionOptions& options)
    : model_from_head_(head.model_from_head), options_(options) {
  constexpr double kPi = 3.14159265358979323846;
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 0x5EA7);
  std::uniform_real_distribution<double> period(8.0, 40.0), phase(0.0, 2 * kPi), unit(-1.0, 1.0);
  for (int k = 0; k < 2; ++k) {
    for (int a = 0; a < 6; ++a) {
      period_s_[k][a] = period(rng);
      phase_[k][a] = phase(rng);
    }
  }
  for (auto& twist : gesture_) {
    for (int a = 0; a < 6; ++a) {
      twist[a] = unit(rng) * (a < 3 ? options.gesture_deg * kPi / 180 : options.gesture_mm * 1e-3);
    }
  }
}

Eigen::Isometry3f SeatedHeadMotion::At(double t,
                                       const std::array<float, kChannelCount>& weights) const {
  constexpr double kPi = 3.14159265358979323846;
  std::array<double, 6> x{};
  for (int a = 0; a < 6; ++a) {
    const double amplitude = a < 3 ? options_.drift_deg * kPi / 180 : options_.drift_mm * 1e-3;
    // Two sinusoids, each half the amplitude: their sum stays within it.
    for (int k = 0; k < 2; ++k)
      x[a] += 0.5 * amplitude * std::sin(2 * kPi * t / period_s_[k][a] + phase_[k][a]);
    for (int c = 0; c < kChannelCount; ++c)
      x[a] += static_cast<double>(std::clamp(weights[c], 0.0f, 1.0f)) * gesture_[c][a];
  }
  const Eigen::Vector3d omega(x[0], x[1], x[2]);
  Eigen::Isometry3d head = Eigen::Isometry3d::Identity();
  if (omega.norm() > 0)
    head.linear() = Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix();
  const Eigen::Vector3d pivot(0.0, 0.0, -0.09);  // 9 cm behind the mouth: the neck's turn.
  head.translation() = pivot - head.linear() * pivot + Eigen::Vector3d(x[3], x[4], x[5]);
  const Eigen::Isometry3d m = model_from_head_.cast<double>();
  return (m * head * m.inverse()).cast<float>();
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
    // The last '@': a head's path may hold one, HOST:PORT never does; a head's path alone (no
    // scene stream) may hold one too.
    const std::size_t at = IsGltfPath(rest) ? std::string::npos : rest.rfind('@');
    std::string who = rest.substr(0, at);
    if (IsGltfPath(who)) {
      spec.head = who;
    } else {
      std::uint64_t value = 0;
      auto [end, ec] = std::from_chars(who.data(), who.data() + who.size(), value);
      if (who.empty() || ec != std::errc() || end != who.data() + who.size()) {
        return Status::Error("--rgbd " + text +
                             ": expected synthetic[:SEED|:HEAD.glb][@HOST:PORT], SEED a "
                             "non-negative integer or HEAD.glb a glTF head (.glb/.gltf), got '" +
                             who + "'");
      }
      spec.seed = value;
    }
    if (at != std::string::npos) {
      const std::string endpoint = rest.substr(at + 1);
      Result<Endpoint> scene = ParseHostPort(endpoint);
      if (!scene.ok())
        return Status::Error("--rgbd " + text + ": the scene stream: " + scene.message());
      spec.scene_host = scene->host;
      spec.scene_port = scene->port;
    }
    return spec;
  }
  return Status::Error("--rgbd '" + text +
                       "': expected openni2[:URI], sequence:DIR or "
                       "synthetic[:SEED|:HEAD.glb][@HOST:PORT]");
}

double DeviceClock::Map(double device_s, double read_s) {
  constexpr double kDrift = 1e-4;  // Crystals are good to about 50 ppm.
  const double observed = read_s - device_s;
  const double estimate = offset_s_ + kDrift * (read_s - seen_s_);
  const bool restarted = device_s < last_device_s_;  // A recording played again from its start.
  last_device_s_ = device_s;
  if (!have_ || restarted || observed <= estimate || observed > estimate + 1.0) {
    have_ = true;
    offset_s_ = observed;
    seen_s_ = read_s;
    return read_s;
  }
  return device_s + estimate;
}

Result<std::unique_ptr<face::RgbdSource>> OpenRgbdSource(const RgbdSpec& spec,
                                                         const RgbdOpenOptions& options) {
  switch (spec.kind) {
    case RgbdSpec::Kind::kOpenNi2: {
      auto camera = face::OpenOpenNi2Source(spec.uri);
      if (!camera.ok())
        return Status::Error("--rgbd openni2" + (spec.uri.empty() ? "" : ":" + spec.uri) + ": " +
                             camera.message());
      return std::unique_ptr<face::RgbdSource>(
          std::make_unique<SteadyStampedCamera>(std::move(*camera)));
    }
    case RgbdSpec::Kind::kSequence: {
      auto reader = face::SequenceReader::Open(spec.dir);
      if (!reader.ok())
        return Status::Error("--rgbd sequence:" + spec.dir + ": " + reader.message());
      return std::unique_ptr<face::RgbdSource>(
          std::make_unique<RealTimeSequence>(std::move(*reader), options.loop_sequence));
    }
    case RgbdSpec::Kind::kSynthetic: {
      Result<SyntheticSubject> subject = LoadSyntheticSubject(spec);
      if (!subject.ok()) return subject.status();
      std::unique_ptr<SceneReceiver> scene;
      if (!spec.scene_host.empty()) {
        auto opened = SceneReceiver::Open(spec.scene_host, spec.scene_port);
        if (!opened.ok()) return opened.status();
        scene = std::move(*opened);
      }
      return std::unique_ptr<face::RgbdSource>(std::make_unique<SyntheticLive>(
          spec, *subject, options.synthetic_fps, options, std::move(scene)));
    }
  }
  return Status::Error("--rgbd: unknown source");
}

Result<std::unique_ptr<PoseSource>> OpenPoseSource(const std::string& endpoint) {
  pose::PoseReceiverOptions options;
  if (Status s = pose::ParsePoseSource(endpoint, &options.address, &options.port); !s.ok())
    return Status::Error("--pose " + endpoint + ": " + s.message());
  auto receiver = pose::PoseReceiver::Open(options);
  if (!receiver.ok()) return Status::Error("--pose " + endpoint + ": " + receiver.message());
  return std::unique_ptr<PoseSource>(
      std::make_unique<UdpPoseSource>(std::move(*receiver), endpoint));
}

Result<std::unique_ptr<PoseSink>> OpenPoseSink(const std::string& endpoint) {
  std::string host;
  std::uint16_t port = 0;
  if (Status s = pose::ParsePoseSource(endpoint, &host, &port); !s.ok())
    return Status::Error("--pose " + endpoint + ": " + s.message());
  auto sender = pose::PoseSender::Open(host + ":" + std::to_string(port));
  if (!sender.ok()) return Status::Error("--pose " + endpoint + ": " + sender.message());
  return std::unique_ptr<PoseSink>(std::make_unique<UdpPoseSink>(std::move(*sender)));
}

}  // namespace facecast::capture::live
