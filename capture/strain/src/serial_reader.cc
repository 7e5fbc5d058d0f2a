#include "facecast/capture/strain/serial_reader.h"

#include <poll.h>
#include <termios.h>

#include <algorithm>
#include <array>
#include <asio.hpp>
#include <cerrno>
#include <charconv>
#include <thread>

#include "facecast/capture/strain/serial_line.h"
#include "facecast/shared/endpoint.h"
#include "facecast/shared/log.h"

namespace facecast::capture::strain {
namespace {

constexpr std::array<unsigned, 22> kBaudRates = {
    1200,   1800,   2400,   4800,    9600,    19200,   38400,   57600,   115200,  230400,  460800,
    500000, 576000, 921600, 1000000, 1152000, 1500000, 2000000, 2500000, 3000000, 3500000, 4000000};

std::string BaudList() {
  std::string list;
  for (const unsigned b : kBaudRates) list += (list.empty() ? "" : ", ") + std::to_string(b);
  return list;
}

std::string OpenAdvice(const asio::error_code& ec) {
  if (ec == asio::error::no_such_device || ec.value() == ENOENT) {
    return "no such device: is the board plugged in? (ls /dev/ttyACM* /dev/ttyUSB* "
           "/dev/serial/by-id/)";
  }
  if (ec.value() == EACCES) {
    return "permission denied: add yourself to the 'dialout' group (usermod -aG dialout USER, "
           "then log in again)";
  }
  if (ec.value() == ENOTTY) return "not a serial port";
  if (ec.value() == EBUSY) return "busy: another program has it open";
  return ec.message();
}

asio::error_code OpenPort(asio::serial_port* port, const std::string& path, unsigned baud) {
  asio::error_code ec;
  port->open(path, ec);
  if (ec) return ec;
  using asio::serial_port_base;
  port->set_option(serial_port_base::baud_rate(baud), ec);
  if (!ec) port->set_option(serial_port_base::character_size(8), ec);
  if (!ec) port->set_option(serial_port_base::parity(serial_port_base::parity::none), ec);
  if (!ec) port->set_option(serial_port_base::stop_bits(serial_port_base::stop_bits::one), ec);
  if (!ec) {
    port->set_option(serial_port_base::flow_control(serial_port_base::flow_control::none), ec);
  }
  // Whatever the kernel buffered before we opened is old: a live reader starts with what comes
  // now.
  if (!ec) ::tcflush(port->native_handle(), TCIFLUSH);
  if (ec) {
    asio::error_code ignored;
    port->close(ignored);
  }
  return ec;
}

}  // namespace

bool IsSupportedBaudRate(unsigned baud) {
  return std::find(kBaudRates.begin(), kBaudRates.end(), baud) != kBaudRates.end();
}

struct SerialStrainReader::Impl {
  enum class State { kIdle, kInLine, kDiscarding };

  asio::io_context io;
  asio::serial_port port{io};
  std::array<char, 512> rx{};
  std::size_t rx_len = 0;
  std::size_t rx_pos = 0;
  std::chrono::steady_clock::time_point rx_arrival;
  std::array<char, kMaxSerialLine> line{};
  std::size_t line_len = 0;
  State state = State::kIdle;
  std::uint64_t garbage_run = 0;
  std::chrono::steady_clock::time_point next_reopen;
  RateLimitedLog log{5, std::chrono::seconds(10)};
};

SerialStrainReader::SerialStrainReader(std::unique_ptr<Impl> impl,
                                       const SerialReaderOptions& options)
    : impl_(std::move(impl)), options_(options), lsb_nv_(options.assumed_lsb_nv) {}
SerialStrainReader::~SerialStrainReader() = default;

Result<std::unique_ptr<SerialStrainReader>> SerialStrainReader::Open(
    const SerialReaderOptions& options) {
  if (options.path.empty()) return Status::Error("serial strain: no device path given");
  if (!IsSupportedBaudRate(options.baud)) {
    return Status::Error("serial strain: " + std::to_string(options.baud) +
                         " is not a serial baud rate (one of " + BaudList() + ")");
  }
  if (options.assumed_lsb_nv < 0.0 || options.assumed_lsb_nv > 1e6) {
    return Status::Error("serial strain: the assumed ADC scale must be in (0, 1e6] nV per code");
  }
  auto impl = std::make_unique<Impl>();
  const asio::error_code ec = OpenPort(&impl->port, options.path, options.baud);
  if (ec) {
    return Status::Error("serial strain: cannot open " + options.path + ": " + OpenAdvice(ec));
  }
  return std::unique_ptr<SerialStrainReader>(new SerialStrainReader(std::move(impl), options));
}

bool SerialStrainReader::connected() const { return impl_->port.is_open(); }

void SerialStrainReader::Disconnect(const char* why) {
  ++stats_.disconnects;
  FACECAST_LOG_WARNING(
      "serial strain: %s went away (%s): unplugged or powered off? Reopening it every %lld ms "
      "until it is back",
      options_.path.c_str(), why, static_cast<long long>(options_.reopen_interval.count()));
  asio::error_code ignored;
  impl_->port.close(ignored);
  impl_->rx_len = impl_->rx_pos = 0;
  impl_->line_len = 0;
  impl_->state = Impl::State::kIdle;
  impl_->garbage_run = 0;
  impl_->next_reopen = std::chrono::steady_clock::now() + options_.reopen_interval;
  // What comes back may be another board, or this one restarted: its sequence and its scale start
  // afresh.
  have_sequence_ = false;
  lsb_nv_ = options_.assumed_lsb_nv;
}

bool SerialStrainReader::TryReopen() {
  impl_->next_reopen = std::chrono::steady_clock::now() + options_.reopen_interval;
  if (OpenPort(&impl_->port, options_.path, options_.baud)) return false;
  ++stats_.reconnects;
  FACECAST_LOG_INFO("serial strain: %s is back", options_.path.c_str());
  return true;
}

bool SerialStrainReader::EndLine(std::chrono::steady_clock::time_point arrival, StrainSample* out) {
  std::size_t n = impl_->line_len;
  impl_->line_len = 0;
  if (n > 0 && impl_->line[n - 1] == '\r') --n;
  ++stats_.datagrams;
  SerialLine line;
  SerialLineDiagnosis why;
  const SerialLineError error = ParseSerialLine({impl_->line.data(), n}, &line, &why);
  std::uint64_t suppressed = 0;
  if (error != SerialLineError::kOk) {
    ++stats_.malformed;
    if (error == SerialLineError::kChecksumMismatch) ++stats_.checksum_failures;
    if (impl_->log.Allow(&suppressed)) {
      if (error == SerialLineError::kChecksumMismatch) {
        FACECAST_LOG_WARNING(
            "serial strain: %s: dropped a %zu-byte line: checksum mismatch (it says %04X, its "
            "bytes "
            "give %04X: noise on the line, or a baud-rate mismatch?) (%llu suppressed)",
            options_.path.c_str(), n, why.stated, why.computed,
            static_cast<unsigned long long>(suppressed));
      } else if (why.field >= 0) {
        FACECAST_LOG_WARNING(
            "serial strain: %s: dropped a %zu-byte line: %s (field %d) (%llu "
            "suppressed)",
            options_.path.c_str(), n, SerialLineErrorName(error), why.field,
            static_cast<unsigned long long>(suppressed));
      } else {
        FACECAST_LOG_WARNING("serial strain: %s: dropped a %zu-byte line: %s (%llu suppressed)",
                             options_.path.c_str(), n, SerialLineErrorName(error),
                             static_cast<unsigned long long>(suppressed));
      }
    }
    return false;
  }
  if (line.kind == SerialLineKind::kHeader) {
    ++stats_.headers;
    if (line.lsb_nv != lsb_nv_) {
      FACECAST_LOG_INFO("serial strain: %s: the board's ADC scale is %.6g nV per code, %d Hz",
                        options_.path.c_str(), line.lsb_nv, line.rate_hz);
    }
    lsb_nv_ = line.lsb_nv;
    return false;
  }
  if (lsb_nv_ <= 0.0) {
    ++stats_.unscaled;
    if (impl_->log.Allow(&suppressed)) {
      FACECAST_LOG_WARNING(
          "serial strain: %s: dropped a sample: no $FCH header has stated the ADC "
          "scale yet (the board sends one every second) (%llu suppressed)",
          options_.path.c_str(), static_cast<unsigned long long>(suppressed));
    }
    return false;
  }
  if (have_sequence_) {
    const auto ahead = static_cast<std::int32_t>(line.sequence - newest_);
    if (ahead == 0) {
      ++stats_.duplicates;
      return false;
    }
    if (ahead > 0) {
      stats_.lost += static_cast<std::uint64_t>(ahead - 1);
    } else {
      ++stats_.restarts;
      FACECAST_LOG_WARNING(
          "serial strain: %s: the sequence went back from %u to %u: the board "
          "restarted",
          options_.path.c_str(), newest_, line.sequence);
    }
  }
  have_sequence_ = true;
  newest_ = line.sequence;
  out->sequence = line.sequence;
  out->device_time_us = line.device_time_us;
  out->arrival = arrival;
  out->late = false;
  const double lsb_v = lsb_nv_ * 1e-9;
  for (int g = 0; g < kGaugeCount; ++g) {
    out->volts(g) = line.codes[static_cast<std::size_t>(g)] * lsb_v;
  }
  ++stats_.delivered;
  return true;
}

bool SerialStrainReader::Consume(char byte, std::chrono::steady_clock::time_point arrival,
                                 StrainSample* out) {
  Impl& s = *impl_;
  const auto start_line = [&s]() {
    s.line[0] = '$';
    s.line_len = 1;
    s.state = Impl::State::kInLine;
  };
  switch (s.state) {
    case Impl::State::kIdle:
      if (byte == '$') {
        if (s.garbage_run > 0) {
          // A partial first line after opening is normal; garbage after data is not.
          const LogLevel level = stats_.datagrams == 0 ? LogLevel::kInfo : LogLevel::kWarning;
          std::uint64_t suppressed = 0;
          if (s.log.Allow(&suppressed)) {
            Log(level,
                "serial strain: %s: skipped %llu bytes outside any line (a board booting, a "
                "partial first line, or the wrong baud rate?) (%llu suppressed)",
                options_.path.c_str(), static_cast<unsigned long long>(s.garbage_run),
                static_cast<unsigned long long>(suppressed));
          }
          s.garbage_run = 0;
        }
        start_line();
      } else if (byte != '\r' && byte != '\n') {
        ++stats_.garbage_bytes;
        ++s.garbage_run;
      }
      return false;
    case Impl::State::kInLine:
      if (byte == '\n') {
        s.state = Impl::State::kIdle;
        return EndLine(arrival, out);
      }
      if (byte == '$') {
        ++stats_.datagrams;
        ++stats_.malformed;
        std::uint64_t suppressed = 0;
        if (s.log.Allow(&suppressed)) {
          FACECAST_LOG_WARNING(
              "serial strain: %s: dropped a line that broke off after %zu bytes "
              "(resynchronised at the next '$') (%llu suppressed)",
              options_.path.c_str(), s.line_len, static_cast<unsigned long long>(suppressed));
        }
        start_line();
        return false;
      }
      if (s.line_len == s.line.size()) {
        ++stats_.datagrams;
        ++stats_.malformed;
        ++stats_.overlong_lines;
        std::uint64_t suppressed = 0;
        if (s.log.Allow(&suppressed)) {
          FACECAST_LOG_WARNING(
              "serial strain: %s: dropped a line longer than %zu bytes (no '\\n': "
              "the wrong baud rate, or not this protocol?) (%llu suppressed)",
              options_.path.c_str(), kMaxSerialLine, static_cast<unsigned long long>(suppressed));
        }
        s.line_len = 0;
        s.state = Impl::State::kDiscarding;
        return false;
      }
      s.line[s.line_len++] = byte;
      return false;
    case Impl::State::kDiscarding:
      if (byte == '\n') {
        s.state = Impl::State::kIdle;
      } else if (byte == '$') {
        start_line();
      } else {
        ++stats_.garbage_bytes;
      }
      return false;
  }
  return false;
}

bool SerialStrainReader::Receive(std::chrono::milliseconds timeout, StrainSample* out) {
  using Clock = std::chrono::steady_clock;
  const auto deadline = Clock::now() + timeout;
  Impl& s = *impl_;
  for (;;) {
    while (s.rx_pos < s.rx_len) {
      if (Consume(s.rx[s.rx_pos++], s.rx_arrival, out)) return true;
    }
    const auto now = Clock::now();
    if (!s.port.is_open()) {
      if (now >= s.next_reopen && TryReopen()) continue;
      if (now >= deadline) return false;
      std::this_thread::sleep_until(std::min(deadline, s.next_reopen));
      continue;
    }
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - now);
    pollfd fd{s.port.native_handle(), POLLIN, 0};
    const int ready = ::poll(&fd, 1, static_cast<int>(std::max<long long>(0, left.count())));
    if (ready == 0) {
      if (Clock::now() >= deadline) return false;
      continue;
    }
    if (ready < 0) {
      if (errno == EINTR) continue;
      Disconnect("poll failed");
      continue;
    }
    asio::error_code ec;
    const std::size_t n = s.port.read_some(asio::buffer(s.rx), ec);
    if (ec == asio::error::would_block || ec == asio::error::try_again) continue;
    if (ec || n == 0) {
      Disconnect(ec ? (ec == asio::error::eof ? "end of file" : "read failed") : "end of file");
      continue;
    }
    s.rx_len = n;
    s.rx_pos = 0;
    s.rx_arrival = Clock::now();
  }
}

Result<StrainSourceSpec> ParseStrainSource(const std::string& text) {
  StrainSourceSpec spec;
  constexpr std::string_view kUdp = "udp://";
  constexpr std::string_view kSerial = "serial:";
  if (text.rfind(kUdp, 0) == 0) {
    spec.kind = StrainSourceSpec::Kind::kUdp;
    Result<Endpoint> endpoint = ParseHostPort(text.substr(kUdp.size()));
    if (!endpoint.ok()) return Status::Error("--strain " + text + ": " + endpoint.message());
    spec.host = endpoint->host;
    spec.port = endpoint->port;
    return spec;
  }
  if (text.rfind(kSerial, 0) == 0) {
    spec.kind = StrainSourceSpec::Kind::kSerial;
    std::string rest = text.substr(kSerial.size());
    const auto at = rest.rfind('@');
    if (at != std::string::npos) {
      const std::string digits = rest.substr(at + 1);
      unsigned baud = 0;
      const auto [ptr, error] = std::from_chars(digits.data(), digits.data() + digits.size(), baud);
      if (digits.empty() || error != std::errc() || ptr != digits.data() + digits.size()) {
        return Status::Error("--strain " + text + ": expected a baud rate after '@', got '" +
                             digits + "'");
      }
      if (!IsSupportedBaudRate(baud)) {
        return Status::Error("--strain " + text + ": " + digits +
                             " is not a serial baud rate (one of " + BaudList() + ")");
      }
      spec.baud = baud;
      rest.resize(at);
    }
    if (rest.empty()) {
      return Status::Error("--strain " + text +
                           ": expected a device path after 'serial:', e.g. "
                           "serial:/dev/ttyACM0@230400");
    }
    spec.path = rest;
    return spec;
  }
  return Status::Error("--strain '" + text +
                       "': expected udp://HOST:PORT or serial:PATH[@BAUD], e.g. "
                       "udp://0.0.0.0:9200 or serial:/dev/ttyACM0@230400");
}

}  // namespace facecast::capture::strain
