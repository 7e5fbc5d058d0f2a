#include "facecast/capture/pose/receiver.h"

#include <poll.h>

#include <array>
#include <asio.hpp>

#include "facecast/shared/endpoint.h"
#include "facecast/shared/log.h"

namespace facecast::capture::pose {

Status ParsePoseSource(const std::string& text, std::string* host, std::uint16_t* port) {
  constexpr std::string_view kUdp = "udp://";
  if (text.rfind(kUdp, 0) != 0) {
    return Status::Error("expected udp://HOST:PORT, e.g. udp://0.0.0.0:9300, got '" + text + "'");
  }
  Result<Endpoint> endpoint = ParseHostPort(text.substr(kUdp.size()));
  if (!endpoint.ok()) return endpoint.status();
  *host = endpoint->host;
  *port = endpoint->port;
  return Status::Ok();
}

struct PoseReceiver::Impl {
  asio::io_context io;
  asio::ip::udp::socket socket{io};
  asio::ip::udp::endpoint from;
  std::array<std::uint8_t, 2048> buffer{};  // Larger than any datagram, so oversize ones show.
  RateLimitedLog log{5, std::chrono::seconds(10)};
};

struct PoseSender::Impl {
  asio::io_context io;
  asio::ip::udp::socket socket{io};
  asio::ip::udp::endpoint to;
  std::array<std::uint8_t, kPoseDatagramSize> buffer{};
};

PoseReceiver::PoseReceiver(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PoseReceiver::~PoseReceiver() = default;

Result<std::unique_ptr<PoseReceiver>> PoseReceiver::Open(const PoseReceiverOptions& options) {
  auto impl = std::make_unique<Impl>();
  asio::error_code ec;
  const auto address = asio::ip::make_address(options.address, ec);
  if (ec) return Status::Error("pose receiver: bad address '" + options.address + "'");
  impl->socket.open(address.is_v6() ? asio::ip::udp::v6() : asio::ip::udp::v4(), ec);
  if (!ec) impl->socket.bind({address, options.port}, ec);
  if (!ec) impl->socket.non_blocking(true, ec);
  if (ec) {
    return Status::Error("pose receiver: cannot bind " + options.address + ":" +
                         std::to_string(options.port) + ": " + ec.message());
  }
  return std::unique_ptr<PoseReceiver>(new PoseReceiver(std::move(impl)));
}

std::uint16_t PoseReceiver::port() const {
  asio::error_code ec;
  return impl_->socket.local_endpoint(ec).port();
}

int PoseReceiver::ReadOne() {
  asio::error_code ec;
  const std::size_t n = impl_->socket.receive_from(asio::buffer(impl_->buffer), impl_->from, 0, ec);
  if (ec == asio::error::would_block || ec == asio::error::try_again) return -1;
  if (ec) return 0;  // ICMP errors and the like on UDP: not a datagram.
  const auto arrival = std::chrono::steady_clock::now();
  ++stats_.datagrams;
  PoseDatagram d;
  const PoseDatagramError error =
      DecodePoseDatagram(std::span<const std::uint8_t>(impl_->buffer.data(), n), &d);
  if (error != PoseDatagramError::kOk) {
    ++stats_.malformed;
    std::uint64_t suppressed = 0;
    if (impl_->log.Allow(&suppressed)) {
      FACECAST_LOG_WARNING("pose receiver: dropped a %zu-byte datagram: %s (%llu suppressed)", n,
                           PoseDatagramErrorName(error),
                           static_cast<unsigned long long>(suppressed));
    }
    return 0;
  }
  if (have_latest_) {
    const auto ahead = static_cast<std::int32_t>(d.sequence - latest_.pose.sequence);
    // Behind the latest in both sequence and time: reordered or repeated on the way. Behind in
    // sequence only (the sender's clock, e.g. XrTime, went on) or far behind: a restarted sender.
    if (ahead <= 0 && ahead >= -64 && d.time_us <= latest_.pose.time_us) {
      ++stats_.stale;
      return 0;
    }
    if (ahead > 0) {
      stats_.lost += static_cast<std::uint64_t>(ahead - 1);
    } else {
      ++stats_.restarts;
    }
  }
  have_latest_ = true;
  latest_.pose = d;
  latest_.arrival = arrival;
  ++stats_.accepted;
  return 1;
}

int PoseReceiver::Poll() {
  int accepted = 0;
  for (;;) {
    const int r = ReadOne();
    if (r < 0) return accepted;
    accepted += r;
  }
}

bool PoseReceiver::Receive(std::chrono::milliseconds timeout, PoseSample* out) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (Poll() > 0) {
      *out = latest_;
      return true;
    }
    const auto left =
        std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return false;
    pollfd fd{impl_->socket.native_handle(), POLLIN, 0};
    ::poll(&fd, 1, static_cast<int>(left.count()));
  }
}

bool PoseReceiver::Latest(PoseSample* out) const {
  if (!have_latest_) return false;
  *out = latest_;
  return true;
}

PoseSender::PoseSender(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PoseSender::~PoseSender() = default;

Result<std::unique_ptr<PoseSender>> PoseSender::Open(const std::string& destination) {
  Result<Endpoint> endpoint = ParseHostPort(destination);
  if (!endpoint.ok()) return Status::Error("pose sender: " + endpoint.message());
  auto impl = std::make_unique<Impl>();
  asio::error_code ec;
  impl->to = {asio::ip::make_address(endpoint->host), endpoint->port};
  impl->socket.open(impl->to.protocol(), ec);
  if (ec) return Status::Error("pose sender: cannot open a UDP socket: " + ec.message());
  return std::unique_ptr<PoseSender>(new PoseSender(std::move(impl)));
}

Status PoseSender::Send(const PoseDatagram& pose) {
  PoseDatagram d = pose;
  d.sequence = next_sequence_++;
  EncodePoseDatagram(d, impl_->buffer);
  return SendRaw(impl_->buffer);
}

Status PoseSender::SendRaw(std::span<const std::uint8_t> bytes) {
  asio::error_code ec;
  impl_->socket.send_to(asio::buffer(bytes.data(), bytes.size()), impl_->to, 0, ec);
  if (ec) return Status::Error("pose sender: send failed: " + ec.message());
  return Status::Ok();
}

}  // namespace facecast::capture::pose
