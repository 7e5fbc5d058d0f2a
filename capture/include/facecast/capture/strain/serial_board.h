// A simulated serial strain board: a pseudo-terminal (openpty) whose slave end is the "device"
// SerialStrainReader opens, and whose master end this class writes the line protocol into
// (serial_line.h), exactly as a microcontroller would over USB CDC. For the tests and for
// `facecast-capture simulate` when there is no board.
//
// Not thread-safe: one thread owns a board.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "facecast/capture/strain/bridge.h"
#include "facecast/capture/strain/types.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

struct SerialBoardOptions {
  // Nanovolts per ADC code. Default: the NI 9236's step at 3.3 V (BridgeConfig::lsb_v()), so the
  // board's volts equal the UDP acquisition unit's.
  double lsb_nv = BridgeConfig{}.lsb_v() * 1e9;
  int rate_hz = 100;
  // A $FCH header before the first sample and then every this many samples (0: only the first).
  int header_every = 100;
  // Like a UART that nobody listens to: when the terminal's buffer is full, bytes are lost
  // (counted in dropped_bytes()) instead of the writer blocking. For a board left running without
  // a reader; the tests keep the default, blocking writes.
  bool drop_when_full = false;
};

class SimulatedSerialBoard {
 public:
  static Result<std::unique_ptr<SimulatedSerialBoard>> Open(const SerialBoardOptions& options);
  ~SimulatedSerialBoard();
  SimulatedSerialBoard(const SimulatedSerialBoard&) = delete;
  SimulatedSerialBoard& operator=(const SimulatedSerialBoard&) = delete;

  // The pseudo-terminal's slave, e.g. /dev/pts/3: what the reader opens.
  const std::string& device_path() const { return device_path_; }
  const SerialBoardOptions& options() const { return options_; }

  // Sends one sample (preceded by a header when one is due) with the next sequence number. Volts
  // become codes by rounding to the nearest step, clamped to 24 bits. Blocks when the pty's buffer
  // is full (nobody reading).
  Status SendSample(std::uint64_t device_time_us, const GaugeVector& volts);
  Status SendHeader();
  // Raw bytes, for tests of hostile input.
  Status SendRaw(std::string_view bytes);
  std::uint32_t next_sequence() const { return next_sequence_; }
  void set_next_sequence(std::uint32_t sequence) { next_sequence_ = sequence; }

  // The board disappears: both ends of the pty close, as when a USB device is unplugged.
  void Unplug();
  bool plugged() const { return master_fd_ >= 0; }
  std::uint64_t dropped_bytes() const { return dropped_bytes_; }

 private:
  SimulatedSerialBoard(int master_fd, int slave_fd, std::string device_path,
                       const SerialBoardOptions& options);
  SerialBoardOptions options_;
  int master_fd_ = -1;
  int slave_fd_ = -1;  // Held open so the pty keeps its buffer while no reader has it open.
  std::string device_path_;
  std::uint32_t next_sequence_ = 0;
  std::uint64_t samples_sent_ = 0;
  std::uint64_t dropped_bytes_ = 0;
};

}  // namespace facecast::capture::strain
