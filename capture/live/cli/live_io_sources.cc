// The sources the "live-io" work provides (the serial strain board, OpenNI2 cameras, the head pose
// datagram), plugged into capture/live's factories when this tree has them. Each is compiled in
// only when its header (serial, OpenNI2: in capture_strain / capture_face) or its library
// (FACECAST_HAVE_CAPTURE_POSE, set by CMake when facecast_capture_pose exists) is there, so this
// part builds with or without them; without one, `run` says "not built yet" for it.
#include "live_io_sources.h"

#include "facecast/capture/live/sources.h"

#if __has_include("facecast/capture/strain/serial_reader.h")
#include "facecast/capture/strain/serial_reader.h"
#define FACECAST_LIVE_SERIAL 1
#endif
#if __has_include("facecast/capture/face/openni2_source.h")
#include "facecast/capture/face/openni2_source.h"
#define FACECAST_LIVE_OPENNI2 1
#endif
#if defined(FACECAST_HAVE_CAPTURE_POSE)
#include "facecast/capture/pose/receiver.h"
#endif

namespace facecast::capture {
namespace {

#if defined(FACECAST_LIVE_SERIAL)
class SerialSource final : public live::StrainSource {
 public:
  SerialSource(std::unique_ptr<strain::SerialStrainReader> reader, std::string what)
      : reader_(std::move(reader)), what_(std::move(what)) {}
  bool Receive(std::chrono::milliseconds timeout, strain::StrainSample* out) override {
    return reader_->Receive(timeout, out);
  }
  live::StrainSourceStats stats() const override {
    const auto& s = reader_->stats();
    return {s.delivered, s.malformed, s.lost, s.reordered, s.duplicates};
  }
  std::string Describe() const override { return what_; }

 private:
  std::unique_ptr<strain::SerialStrainReader> reader_;
  std::string what_;
};

Result<std::unique_ptr<live::StrainSource>> OpenSerial(const live::StrainSpec& spec,
                                                       const strain::BridgeConfig&) {
  strain::SerialReaderOptions options;
  options.path = spec.device;
  options.baud = static_cast<unsigned>(spec.baud);
  auto reader = strain::SerialStrainReader::Open(options);
  if (!reader.ok())
    return Status::Error("--strain serial:" + spec.device + ": " + reader.message());
  return std::unique_ptr<live::StrainSource>(std::make_unique<SerialSource>(
      std::move(*reader), "serial:" + spec.device + "@" + std::to_string(spec.baud)));
}
#endif

#if defined(FACECAST_HAVE_CAPTURE_POSE)
class UdpPoseSource final : public live::PoseSource {
 public:
  UdpPoseSource(std::unique_ptr<pose::PoseReceiver> receiver, std::string what)
      : receiver_(std::move(receiver)), what_(std::move(what)) {}
  bool Receive(std::chrono::milliseconds timeout, live::PoseSample* out) override {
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

class UdpPoseSink final : public live::PoseSink {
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

Result<std::unique_ptr<live::PoseSource>> OpenPoseSource(const std::string& endpoint) {
  pose::PoseReceiverOptions options;
  if (Status s = pose::ParsePoseSource(endpoint, &options.address, &options.port); !s.ok())
    return Status::Error("--pose " + endpoint + ": " + s.message());
  auto receiver = pose::PoseReceiver::Open(options);
  if (!receiver.ok()) return Status::Error("--pose " + endpoint + ": " + receiver.message());
  return std::unique_ptr<live::PoseSource>(
      std::make_unique<UdpPoseSource>(std::move(*receiver), endpoint));
}

Result<std::unique_ptr<live::PoseSink>> OpenPoseSink(const std::string& endpoint) {
  std::string host;
  std::uint16_t port = 0;
  if (Status s = pose::ParsePoseSource(endpoint, &host, &port); !s.ok())
    return Status::Error("--pose " + endpoint + ": " + s.message());
  auto sender = pose::PoseSender::Open(host + ":" + std::to_string(port));
  if (!sender.ok()) return Status::Error("--pose " + endpoint + ": " + sender.message());
  return std::unique_ptr<live::PoseSink>(std::make_unique<UdpPoseSink>(std::move(*sender)));
}
#endif

}  // namespace

void RegisterLiveIoSources() {
#if defined(FACECAST_LIVE_SERIAL)
  live::RegisterSerialStrainFactory(&OpenSerial);
#endif
#if defined(FACECAST_LIVE_OPENNI2)
  live::RegisterOpenNi2Factory(&face::OpenOpenNi2Source);
#endif
#if defined(FACECAST_HAVE_CAPTURE_POSE)
  live::RegisterPoseFactories(&OpenPoseSource, &OpenPoseSink);
#endif
}

}  // namespace facecast::capture
