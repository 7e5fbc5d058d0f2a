// One interface over the two strain acquisition paths, so that `run --strain` and `enrol
// --strain` take either form: "udp://HOST:PORT" (StrainReceiver, the 52-byte datagram) or
// "serial:PATH[@BAUD]" (SerialStrainReader, the line protocol). See ParseStrainSource.
//
// Receive allocates nothing after Open (both readers' guarantee); one virtual call per sample.
// Not thread-safe: one thread owns an input.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include "facecast/capture/strain/acquisition.h"
#include "facecast/capture/strain/serial_reader.h"

namespace facecast::capture::strain {

class StrainInput {
 public:
  virtual ~StrainInput() = default;
  // Waits up to `timeout` for the next valid sample: true with *out filled, false on timeout.
  virtual bool Receive(std::chrono::milliseconds timeout, StrainSample* out) = 0;
  // The common counters (datagrams or lines, delivered, malformed, lost, reordered, duplicates).
  virtual const ReceiverStats& stats() const = 0;
  // The source as given, e.g. "udp://127.0.0.1:9200" (with the bound port when it was 0).
  virtual const std::string& description() const = 0;
  // False while a serial device is gone (a UDP socket is always connected).
  virtual bool connected() const = 0;
};

// Opens what `spec` names. `bridge` converts the UDP path's codes to volts (the serial board
// states its own scale).
Result<std::unique_ptr<StrainInput>> OpenStrainInput(const StrainSourceSpec& spec,
                                                     const BridgeConfig& bridge = {});
// ParseStrainSource + OpenStrainInput.
Result<std::unique_ptr<StrainInput>> OpenStrainInput(const std::string& source,
                                                     const BridgeConfig& bridge = {});

}  // namespace facecast::capture::strain
