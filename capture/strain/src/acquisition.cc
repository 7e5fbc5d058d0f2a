#include "facecast/capture/strain/acquisition.h"

#include <poll.h>

#include <array>
#include <asio.hpp>
#include <charconv>

#include "facecast/shared/endpoint.h"
#include "facecast/shared/log.h"

namespace facecast::capture::strain {

struct StrainReceiver::Impl {
  asio::io_context io;
  asio::ip::udp::socket socket{io};
  asio::ip::udp::endpoint from;
  std::array<std::uint8_t, 2048> buffer{};  // Larger than any datagram, so oversize ones show.
  RateLimitedLog log{5, std::chrono::seconds(10)};
};

struct StrainSender::Impl {
  asio::io_context io;
  asio::ip::udp::socket socket{io};
  asio::ip::udp::endpoint to;
  std::array<std::uint8_t, kDatagramSize> buffer{};
};

StrainReceiver::StrainReceiver(std::unique_ptr<Impl> impl, const ReceiverOptions& options)
    : impl_(std::move(impl)), options_(options) {}
StrainReceiver::~StrainReceiver() = default;

Result<std::unique_ptr<StrainReceiver>> StrainReceiver::Open(const ReceiverOptions& options) {
  auto impl = std::make_unique<Impl>();
  asio::error_code ec;
  const auto address = asio::ip::make_address(options.address, ec);
  if (ec) return Status::Error("strain receiver: bad address '" + options.address + "'");
  impl->socket.open(address.is_v6() ? asio::ip::udp::v6() : asio::ip::udp::v4(), ec);
  if (!ec) impl->socket.bind({address, options.port}, ec);
  if (!ec) impl->socket.non_blocking(true, ec);
  if (ec) {
    return Status::Error("strain receiver: cannot bind " + options.address + ":" +
                         std::to_string(options.port) + ": " + ec.message());
  }
  return std::unique_ptr<StrainReceiver>(new StrainReceiver(std::move(impl), options));
}

std::uint16_t StrainReceiver::port() const {
  asio::error_code ec;
  return impl_->socket.local_endpoint(ec).port();
}

bool StrainReceiver::Track(std::uint32_t sequence, bool* late) {
  *late = false;
  if (!have_sequence_) {
    have_sequence_ = true;
    newest_ = sequence;
    window_ = 1;
    return true;
  }
  const auto ahead = static_cast<std::int32_t>(sequence - newest_);
  if (ahead > 0) {
    stats_.lost += static_cast<std::uint64_t>(ahead - 1);
    window_ = ahead >= 64 ? 1 : (window_ << ahead) | 1;
    newest_ = sequence;
    return true;
  }
  const auto age = static_cast<std::uint32_t>(-static_cast<std::int64_t>(ahead));
  if (age < 64 && (window_ >> age) & 1) {
    ++stats_.duplicates;
    return false;
  }
  if (age < 64) window_ |= std::uint64_t{1} << age;
  ++stats_.reordered;
  if (stats_.lost > 0) --stats_.lost;
  *late = true;
  return true;
}

bool StrainReceiver::Receive(std::chrono::milliseconds timeout, StrainSample* out) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    asio::error_code ec;
    const std::size_t n =
        impl_->socket.receive_from(asio::buffer(impl_->buffer), impl_->from, 0, ec);
    if (ec == asio::error::would_block || ec == asio::error::try_again) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return false;
      pollfd fd{impl_->socket.native_handle(), POLLIN, 0};
      ::poll(&fd, 1, static_cast<int>(left.count()));
      continue;
    }
    const auto arrival = std::chrono::steady_clock::now();
    if (ec) {
      // ICMP errors and the like on UDP: not a datagram; try again.
      if (std::chrono::steady_clock::now() >= deadline) return false;
      continue;
    }
    ++stats_.datagrams;
    StrainDatagram d;
    const DatagramError error =
        DecodeDatagram(std::span<const std::uint8_t>(impl_->buffer.data(), n), &d);
    if (error != DatagramError::kOk) {
      ++stats_.malformed;
      std::uint64_t suppressed = 0;
      if (impl_->log.Allow(&suppressed)) {
        FACECAST_LOG_WARNING("strain receiver: dropped a %zu-byte datagram: %s (%llu suppressed)",
                             n, DatagramErrorName(error),
                             static_cast<unsigned long long>(suppressed));
      }
      continue;
    }
    bool late = false;
    if (!Track(d.sequence, &late)) continue;
    out->sequence = d.sequence;
    out->device_time_us = d.device_time_us;
    out->arrival = arrival;
    out->late = late;
    for (int g = 0; g < kGaugeCount; ++g) out->volts(g) = CodeToVolts(d.codes[g], options_.bridge);
    ++stats_.delivered;
    return true;
  }
}

StrainSender::StrainSender(std::unique_ptr<Impl> impl, const BridgeConfig& bridge)
    : impl_(std::move(impl)), bridge_(bridge) {}
StrainSender::~StrainSender() = default;

Result<std::unique_ptr<StrainSender>> StrainSender::Open(const std::string& destination,
                                                         const BridgeConfig& bridge) {
  Result<Endpoint> endpoint = ParseHostPort(destination);
  if (!endpoint.ok()) return endpoint.status();
  auto impl = std::make_unique<Impl>();
  asio::error_code ec;
  impl->to = {asio::ip::make_address(endpoint->host), endpoint->port};
  impl->socket.open(impl->to.protocol(), ec);
  if (ec) return Status::Error("strain sender: cannot open a UDP socket: " + ec.message());
  return std::unique_ptr<StrainSender>(new StrainSender(std::move(impl), bridge));
}

Status StrainSender::Send(std::uint64_t device_time_us, const GaugeVector& volts) {
  StrainDatagram d;
  d.sequence = next_sequence_++;
  d.device_time_us = device_time_us;
  for (int g = 0; g < kGaugeCount; ++g) d.codes[g] = VoltsToCode(volts(g), bridge_);
  EncodeDatagram(d, impl_->buffer);
  return SendRaw(impl_->buffer);
}

Status StrainSender::SendRaw(std::span<const std::uint8_t> bytes) {
  asio::error_code ec;
  impl_->socket.send_to(asio::buffer(bytes.data(), bytes.size()), impl_->to, 0, ec);
  if (ec) return Status::Error("strain sender: send failed: " + ec.message());
  return Status::Ok();
}

}  // namespace facecast::capture::strain
