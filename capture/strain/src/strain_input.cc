#include "facecast/capture/strain/strain_input.h"

namespace facecast::capture::strain {
namespace {

class UdpInput final : public StrainInput {
 public:
  explicit UdpInput(std::unique_ptr<StrainReceiver> receiver, const std::string& host)
      : receiver_(std::move(receiver)),
        description_("udp://" + host + ":" + std::to_string(receiver_->port())) {}
  bool Receive(std::chrono::milliseconds timeout, StrainSample* out) override {
    return receiver_->Receive(timeout, out);
  }
  const ReceiverStats& stats() const override { return receiver_->stats(); }
  const std::string& description() const override { return description_; }
  bool connected() const override { return true; }

 private:
  std::unique_ptr<StrainReceiver> receiver_;
  std::string description_;
};

class SerialInput final : public StrainInput {
 public:
  SerialInput(std::unique_ptr<SerialStrainReader> reader, unsigned baud)
      : reader_(std::move(reader)),
        description_("serial:" + reader_->path() + "@" + std::to_string(baud)) {}
  bool Receive(std::chrono::milliseconds timeout, StrainSample* out) override {
    return reader_->Receive(timeout, out);
  }
  const ReceiverStats& stats() const override { return reader_->stats(); }
  const std::string& description() const override { return description_; }
  bool connected() const override { return reader_->connected(); }

 private:
  std::unique_ptr<SerialStrainReader> reader_;
  std::string description_;
};

}  // namespace

Result<std::unique_ptr<StrainInput>> OpenStrainInput(const StrainSourceSpec& spec,
                                                     const BridgeConfig& bridge) {
  if (spec.kind == StrainSourceSpec::Kind::kUdp) {
    ReceiverOptions options;
    options.address = spec.host;
    options.port = spec.port;
    options.bridge = bridge;
    auto receiver = StrainReceiver::Open(options);
    if (!receiver.ok()) return receiver.status();
    return std::unique_ptr<StrainInput>(new UdpInput(std::move(receiver).value(), spec.host));
  }
  SerialReaderOptions options;
  options.path = spec.path;
  options.baud = spec.baud;
  auto reader = SerialStrainReader::Open(options);
  if (!reader.ok()) return reader.status();
  return std::unique_ptr<StrainInput>(new SerialInput(std::move(reader).value(), spec.baud));
}

Result<std::unique_ptr<StrainInput>> OpenStrainInput(const std::string& source,
                                                     const BridgeConfig& bridge) {
  auto spec = ParseStrainSource(source);
  if (!spec.ok()) return spec.status();
  return OpenStrainInput(*spec, bridge);
}

}  // namespace facecast::capture::strain
