// Strain acquisition from a microcontroller board on a serial port (USB CDC /dev/ttyACM*, or a
// USB-UART /dev/ttyUSB*), speaking the line protocol of serial_line.h over Asio's serial_port.
//
// The reader has the shape of StrainReceiver (acquisition.h): Receive(timeout, sample) and stats(),
// so `facecast-capture run --strain serial:PATH[@BAUD]` uses either. It resynchronises on every
// '$': a partial first line, garbage between lines, a corrupt or overlong line each cost a counter
// and a rate-limited log line that says what happened. A board that disappears (unplugged: the read
// fails) is logged once, and Receive reopens PATH every `reopen_interval` until it comes back
// (udev's /dev/serial/by-id/ links keep a stable PATH across re-plugging).
//
// After Open, Receive allocates nothing. Not thread-safe: one thread owns a reader.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "facecast/capture/strain/acquisition.h"
#include "facecast/capture/strain/bridge.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

inline constexpr unsigned kDefaultSerialBaud = 230400;

// True for the rates a POSIX serial port can be set to (termios B constants), 1200 .. 4000000.
bool IsSupportedBaudRate(unsigned baud);

struct SerialReaderOptions {
  std::string path;  // e.g. /dev/ttyACM0 or /dev/serial/by-id/usb-...
  unsigned baud = kDefaultSerialBaud;
  // The ADC scale before the board's first $FCH header, in nanovolts per code; 0 = drop samples
  // until a header states it (counted as `unscaled`).
  double assumed_lsb_nv = 0.0;
  std::chrono::milliseconds reopen_interval{250};
};

// ReceiverStats (datagrams = lines that ended, delivered, malformed = lines that failed to parse,
// lost = sequence gaps, duplicates = a repeated sequence; reordered stays 0 on a serial line), and
// what only a serial line has.
struct SerialReaderStats : ReceiverStats {
  std::uint64_t checksum_failures = 0;  // Part of malformed.
  std::uint64_t overlong_lines = 0;     // Longer than kMaxSerialLine; part of malformed.
  std::uint64_t garbage_bytes = 0;      // Bytes outside any line (before a '$').
  std::uint64_t headers = 0;            // $FCH lines accepted.
  std::uint64_t unscaled = 0;           // Samples dropped: no header yet and no assumed scale.
  std::uint64_t restarts = 0;           // The sequence went backwards: the board restarted.
  std::uint64_t disconnects = 0;        // The device went away.
  std::uint64_t reconnects = 0;         // ... and came back.
};

class SerialStrainReader {
 public:
  // Fails, saying why and what to try, when PATH cannot be opened or BAUD is not a serial rate.
  static Result<std::unique_ptr<SerialStrainReader>> Open(const SerialReaderOptions& options);
  ~SerialStrainReader();
  SerialStrainReader(const SerialStrainReader&) = delete;
  SerialStrainReader& operator=(const SerialStrainReader&) = delete;

  // Waits up to `timeout` for the next valid sample: true with *out filled, false on timeout (also
  // while the device is gone; see connected()).
  bool Receive(std::chrono::milliseconds timeout, StrainSample* out);
  const SerialReaderStats& stats() const { return stats_; }
  bool connected() const;
  // Nanovolts per code in use (0 before a header when none is assumed).
  double lsb_nv() const { return lsb_nv_; }
  const std::string& path() const { return options_.path; }

 private:
  struct Impl;
  SerialStrainReader(std::unique_ptr<Impl> impl, const SerialReaderOptions& options);
  // Feeds one byte to the line assembler; true when it completed a valid sample into *out.
  bool Consume(char byte, std::chrono::steady_clock::time_point arrival, StrainSample* out);
  bool EndLine(std::chrono::steady_clock::time_point arrival, StrainSample* out);
  void Disconnect(const char* why);
  bool TryReopen();

  std::unique_ptr<Impl> impl_;
  SerialReaderOptions options_;
  SerialReaderStats stats_;
  double lsb_nv_ = 0.0;
  bool have_sequence_ = false;
  std::uint32_t newest_ = 0;
};

// A strain source as `run --strain` names it: "udp://HOST:PORT" (numeric IPv4) or
// "serial:PATH[@BAUD]" (BAUD defaults to kDefaultSerialBaud).
struct StrainSourceSpec {
  enum class Kind { kUdp, kSerial };
  Kind kind = Kind::kUdp;
  std::string host;  // kUdp
  std::uint16_t port = 0;
  std::string path;  // kSerial
  unsigned baud = kDefaultSerialBaud;
};
Result<StrainSourceSpec> ParseStrainSource(const std::string& text);

}  // namespace facecast::capture::strain
