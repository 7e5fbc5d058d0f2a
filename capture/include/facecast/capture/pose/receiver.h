// Head pose over UDP: PoseReceiver keeps the latest valid pose of a tracker application's stream
// (datagram.h); PoseSender is that application's end, for the simulated headset and the tests.
//
// A malformed datagram costs a counter and a rate-limited log line. The newest sequence number
// wins: a datagram up to 64 behind the latest, and no newer in time, is stale and dropped; one
// further behind, or behind in sequence but newer in time, means the sender restarted, and it is
// taken. After Open, nothing allocates. Not thread-safe: one thread
// owns a receiver (the capture loop polls it once per frame).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "facecast/capture/pose/datagram.h"
#include "facecast/shared/status.h"

namespace facecast::capture::pose {

struct PoseSample {
  PoseDatagram pose;
  std::chrono::steady_clock::time_point arrival;
};

struct PoseReceiverStats {
  std::uint64_t datagrams = 0;  // Everything that arrived.
  std::uint64_t accepted = 0;   // Became the latest pose.
  std::uint64_t malformed = 0;  // Failed DecodePoseDatagram.
  std::uint64_t stale = 0;      // Older than the latest; dropped.
  std::uint64_t lost = 0;       // Sequence numbers skipped.
  std::uint64_t restarts = 0;   // The sequence jumped far back: the sender restarted.
};

struct PoseReceiverOptions {
  std::string address = "127.0.0.1";  // Where to bind.
  std::uint16_t port = 0;             // 0: an ephemeral port (see port()).
};

class PoseReceiver {
 public:
  static Result<std::unique_ptr<PoseReceiver>> Open(const PoseReceiverOptions& options);
  ~PoseReceiver();
  PoseReceiver(const PoseReceiver&) = delete;
  PoseReceiver& operator=(const PoseReceiver&) = delete;

  std::uint16_t port() const;
  // Reads every datagram already waiting, without blocking; returns how many became the latest.
  int Poll();
  // Waits up to `timeout` for a datagram that becomes the latest pose; true with *out filled.
  bool Receive(std::chrono::milliseconds timeout, PoseSample* out);
  // The latest valid pose: false before the first.
  bool Latest(PoseSample* out) const;
  const PoseReceiverStats& stats() const { return stats_; }

 private:
  struct Impl;
  explicit PoseReceiver(std::unique_ptr<Impl> impl);
  // One datagram from the socket: -1 none waiting, 0 read but not accepted, 1 accepted.
  int ReadOne();

  std::unique_ptr<Impl> impl_;
  PoseReceiverStats stats_;
  bool have_latest_ = false;
  PoseSample latest_;
};

class PoseSender {
 public:
  // `destination` "HOST:PORT" (numeric IPv4).
  static Result<std::unique_ptr<PoseSender>> Open(const std::string& destination);
  ~PoseSender();
  PoseSender(const PoseSender&) = delete;
  PoseSender& operator=(const PoseSender&) = delete;

  // Sends the pose with the next sequence number (its own `sequence` is ignored). Allocation-free.
  Status Send(const PoseDatagram& pose);
  Status SendRaw(std::span<const std::uint8_t> bytes);
  std::uint32_t next_sequence() const { return next_sequence_; }
  void set_next_sequence(std::uint32_t sequence) { next_sequence_ = sequence; }

 private:
  struct Impl;
  explicit PoseSender(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  std::uint32_t next_sequence_ = 0;
};

// "udp://HOST:PORT" (numeric IPv4, port 1..65535), as `run --pose` takes it.
Status ParsePoseSource(const std::string& text, std::string* host, std::uint16_t* port);

}  // namespace facecast::capture::pose
