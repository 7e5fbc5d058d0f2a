// Strain acquisition over UDP: the receiving end (the capture PC) and a sending end (the simulated
// acquisition unit, or a replay of a recording).
//
// StrainReceiver binds a UDP socket, decodes datagrams (datagram.h), timestamps each on arrival
// (steady clock), and keeps counters: a malformed datagram costs one counter increment and a
// rate-limited log line, nothing else. Sequence numbers give loss and reordering: a 64-entry window
// behind the newest sequence tells a late datagram (delivered once, counted as reordered, no longer
// counted as lost) from a duplicate (dropped). After Open, Receive allocates nothing.
//
// Not thread-safe: one thread owns a receiver (or a sender).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "facecast/capture/strain/bridge.h"
#include "facecast/capture/strain/datagram.h"
#include "facecast/capture/strain/types.h"
#include "facecast/shared/status.h"

namespace facecast::capture::strain {

struct StrainSample {
  std::uint32_t sequence = 0;
  std::uint64_t device_time_us = 0;
  std::chrono::steady_clock::time_point arrival;
  GaugeVector volts = GaugeVector::Zero();
  bool late = false;  // Arrived after a newer sequence number.
};

struct ReceiverStats {
  std::uint64_t datagrams = 0;   // Everything that arrived.
  std::uint64_t delivered = 0;   // Valid samples returned by Receive.
  std::uint64_t malformed = 0;   // Failed DecodeDatagram.
  std::uint64_t lost = 0;        // Sequence numbers skipped and not (yet) seen.
  std::uint64_t reordered = 0;   // Arrived late (after a newer one).
  std::uint64_t duplicates = 0;  // Seen before; dropped.
};

struct ReceiverOptions {
  std::string address = "127.0.0.1";  // Where to bind.
  std::uint16_t port = 0;             // 0: an ephemeral port (see StrainReceiver::port()).
  BridgeConfig bridge;
};

class StrainReceiver {
 public:
  static Result<std::unique_ptr<StrainReceiver>> Open(const ReceiverOptions& options);
  ~StrainReceiver();
  StrainReceiver(const StrainReceiver&) = delete;
  StrainReceiver& operator=(const StrainReceiver&) = delete;

  std::uint16_t port() const;
  // Waits up to `timeout` for the next valid sample: true with *out filled, false on timeout.
  bool Receive(std::chrono::milliseconds timeout, StrainSample* out);
  const ReceiverStats& stats() const { return stats_; }

 private:
  struct Impl;
  explicit StrainReceiver(std::unique_ptr<Impl> impl, const ReceiverOptions& options);
  // Classifies a sequence number; false when the datagram must be dropped (duplicate).
  bool Track(std::uint32_t sequence, bool* late);

  std::unique_ptr<Impl> impl_;
  ReceiverOptions options_;
  ReceiverStats stats_;
  bool have_sequence_ = false;
  std::uint32_t newest_ = 0;
  std::uint64_t window_ = 0;  // Bit i: newest_ − i was received.
};

class StrainSender {
 public:
  // `destination` "HOST:PORT" (shared/endpoint.h: IPv4, localhost or [IPv6]).
  static Result<std::unique_ptr<StrainSender>> Open(const std::string& destination,
                                                    const BridgeConfig& bridge);
  ~StrainSender();
  StrainSender(const StrainSender&) = delete;
  StrainSender& operator=(const StrainSender&) = delete;

  // Sends one sample with the next sequence number. Allocation-free.
  Status Send(std::uint64_t device_time_us, const GaugeVector& volts);
  // Sends raw bytes (for tests of malformed input).
  Status SendRaw(std::span<const std::uint8_t> bytes);
  std::uint32_t next_sequence() const { return next_sequence_; }
  void set_next_sequence(std::uint32_t sequence) { next_sequence_ = sequence; }

 private:
  struct Impl;
  StrainSender(std::unique_ptr<Impl> impl, const BridgeConfig& bridge);
  std::unique_ptr<Impl> impl_;
  BridgeConfig bridge_;
  std::uint32_t next_sequence_ = 0;
};

}  // namespace facecast::capture::strain
