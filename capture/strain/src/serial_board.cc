#include "facecast/capture/strain/serial_board.h"

#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "facecast/capture/strain/serial_line.h"

namespace facecast::capture::strain {

SimulatedSerialBoard::SimulatedSerialBoard(int master_fd, int slave_fd, std::string device_path,
                                           const SerialBoardOptions& options)
    : options_(options),
      master_fd_(master_fd),
      slave_fd_(slave_fd),
      device_path_(std::move(device_path)) {}

SimulatedSerialBoard::~SimulatedSerialBoard() { Unplug(); }

Result<std::unique_ptr<SimulatedSerialBoard>> SimulatedSerialBoard::Open(
    const SerialBoardOptions& options) {
  if (!(options.lsb_nv > 0.0) || options.rate_hz <= 0 || options.header_every < 0) {
    return Status::Error("simulated serial board: lsb_nv and rate_hz must be positive");
  }
  termios raw{};
  cfmakeraw(&raw);
  cfsetispeed(&raw, B230400);
  cfsetospeed(&raw, B230400);
  int master = -1;
  int slave = -1;
  std::array<char, 128> name{};
  if (::openpty(&master, &slave, name.data(), &raw, nullptr) != 0) {
    return Status::Error(std::string("simulated serial board: openpty failed: ") +
                         std::strerror(errno));
  }
  if (options.drop_when_full) ::fcntl(master, F_SETFL, ::fcntl(master, F_GETFL) | O_NONBLOCK);
  return std::unique_ptr<SimulatedSerialBoard>(
      new SimulatedSerialBoard(master, slave, name.data(), options));
}

void SimulatedSerialBoard::Unplug() {
  if (master_fd_ >= 0) ::close(master_fd_);
  if (slave_fd_ >= 0) ::close(slave_fd_);
  master_fd_ = slave_fd_ = -1;
}

Status SimulatedSerialBoard::SendRaw(std::string_view bytes) {
  if (master_fd_ < 0) return Status::Error("simulated serial board: unplugged");
  while (!bytes.empty()) {
    const ssize_t n = ::write(master_fd_, bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN && options_.drop_when_full) {
        dropped_bytes_ += bytes.size();
        return Status::Ok();
      }
      return Status::Error(std::string("simulated serial board: write failed: ") +
                           std::strerror(errno));
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return Status::Ok();
}

Status SimulatedSerialBoard::SendHeader() {
  std::array<char, kMaxSerialLine> line{};
  const std::size_t n = FormatSerialHeader(options_.lsb_nv, options_.rate_hz, line);
  return SendRaw({line.data(), n});
}

Status SimulatedSerialBoard::SendSample(std::uint64_t device_time_us, const GaugeVector& volts) {
  if (samples_sent_ == 0 ||
      (options_.header_every > 0 &&
       samples_sent_ % static_cast<std::uint64_t>(options_.header_every) == 0)) {
    FACECAST_RETURN_IF_ERROR(SendHeader());
  }
  std::array<std::int32_t, kGaugeCount> codes{};
  const double lsb_v = options_.lsb_nv * 1e-9;
  for (int g = 0; g < kGaugeCount; ++g) {
    const double code = std::round(volts(g) / lsb_v);
    codes[static_cast<std::size_t>(g)] = static_cast<std::int32_t>(
        std::clamp(code, static_cast<double>(kMinSerialCode), static_cast<double>(kMaxSerialCode)));
  }
  std::array<char, kMaxSerialLine> line{};
  const std::size_t n = FormatSerialSample(next_sequence_, device_time_us, codes, line);
  FACECAST_RETURN_IF_ERROR(SendRaw({line.data(), n}));
  ++next_sequence_;
  ++samples_sent_;
  return Status::Ok();
}

}  // namespace facecast::capture::strain
