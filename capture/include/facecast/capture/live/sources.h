// The live sensor sources of `facecast-capture run`, behind small interfaces so that each one can
// be built (and tested) apart from the loop:
//   StrainSource  udp://HOST:PORT (the 52-byte acquisition datagram, strain/acquisition.h) or
//                 serial:/dev/ttyACM0[@BAUD] (a microcontroller board; its reader registers itself
//                 through RegisterSerialStrainFactory)
//   RgbdSource    sequence:DIR (a recorded folder played at its timestamps),
//   synthetic[:SEED[@HOST:PORT]]
//                 (the synthetic camera, live; scene.h) or openni2[:URI] (RegisterOpenNi2Factory)
//   PoseSource    udp://HOST:PORT (the head pose datagram; RegisterPoseFactory)
// Each source is owned by one thread of the loop; Receive/Next block for at most their timeout.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "facecast/capture/face/sequence.h"
#include "facecast/capture/strain/acquisition.h"
#include "facecast/shared/frame.h"
#include "facecast/shared/status.h"

namespace facecast::capture::live {

// ---- Strain -------------------------------------------------------------------------------------

struct StrainSourceStats {
  std::uint64_t delivered = 0;  // Samples returned.
  std::uint64_t malformed = 0;  // Datagrams / lines rejected.
  std::uint64_t lost = 0;       // Sequence numbers skipped.
  std::uint64_t reordered = 0;
  std::uint64_t duplicates = 0;
};

class StrainSource {
 public:
  virtual ~StrainSource() = default;
  // Waits up to `timeout` for the next sample: true with *out filled (volts, device time, arrival
  // on the steady clock), false on timeout. Allocation-free.
  virtual bool Receive(std::chrono::milliseconds timeout, strain::StrainSample* out) = 0;
  virtual StrainSourceStats stats() const = 0;
  // "udp://127.0.0.1:9200", "serial:/dev/ttyACM0@115200": for messages.
  virtual std::string Describe() const = 0;
};

struct StrainSpec {
  enum class Kind { kUdp, kSerial } kind = Kind::kUdp;
  std::string host;        // udp
  std::uint16_t port = 0;  // udp; 0 = an ephemeral port
  std::string device;      // serial
  int baud = 115200;       // serial
};

// "udp://HOST:PORT" or "serial:DEVICE[@BAUD]"; the error says which form was expected.
Result<StrainSpec> ParseStrainSpec(const std::string& text);

using SerialStrainFactory = Result<std::unique_ptr<StrainSource>> (*)(
    const StrainSpec& spec, const strain::BridgeConfig& bridge);
// The serial board reader registers itself here (a static initialiser in its translation unit).
void RegisterSerialStrainFactory(SerialStrainFactory factory);

Result<std::unique_ptr<StrainSource>> OpenStrainSource(const StrainSpec& spec,
                                                       const strain::BridgeConfig& bridge);

// ---- RGB-D --------------------------------------------------------------------------------------

struct RgbdSpec {
  enum class Kind { kOpenNi2, kSequence, kSynthetic } kind = Kind::kSynthetic;
  std::string uri;         // openni2: device URI or .oni file ("" = any device)
  std::string dir;         // sequence
  std::uint64_t seed = 1;  // synthetic: the person (avatar SEED) and the camera's noise
  std::string scene_host;  // synthetic@HOST:PORT: the scene comes from `simulate --live`
  std::uint16_t scene_port = 0;
};

// "openni2[:URI]", "sequence:DIR", "synthetic[:SEED[@HOST:PORT]]".
Result<RgbdSpec> ParseRgbdSpec(const std::string& text);

// A live RGB-D source: face::RgbdSource whose Next() blocks until the next frame is due (a live
// camera's rate, a recording's timestamps) and stamps RgbdFrame::time_s in seconds on the steady
// clock (std::chrono::steady_clock, the loop's clock).
using OpenNi2Factory = Result<std::unique_ptr<face::RgbdSource>> (*)(const std::string& uri);
void RegisterOpenNi2Factory(OpenNi2Factory factory);

struct RgbdOpenOptions {
  double synthetic_fps = 30;   // synthetic without a scene stream
  bool loop_sequence = false;  // sequence: start again at the end
};
Result<std::unique_ptr<face::RgbdSource>> OpenRgbdSource(const RgbdSpec& spec,
                                                         const RgbdOpenOptions& options = {});

// ---- Head pose ----------------------------------------------------------------------------------

struct PoseSample {
  std::uint64_t time_us = 0;  // Sender's timestamp.
  std::chrono::steady_clock::time_point arrival;
  HeadPose pose;
  bool tracked = true;  // False: the tracker says it lost the head (the pose is meaningless).
};

class PoseSource {
 public:
  virtual ~PoseSource() = default;
  virtual bool Receive(std::chrono::milliseconds timeout, PoseSample* out) = 0;
  virtual std::string Describe() const = 0;
};
// The sending end, for the simulated headset.
class PoseSink {
 public:
  virtual ~PoseSink() = default;
  virtual Status Send(std::uint64_t time_us, const HeadPose& pose) = 0;
};

using PoseSourceFactory = Result<std::unique_ptr<PoseSource>> (*)(const std::string& endpoint);
using PoseSinkFactory = Result<std::unique_ptr<PoseSink>> (*)(const std::string& endpoint);
// The pose datagram's reader and writer register themselves here.
void RegisterPoseFactories(PoseSourceFactory source, PoseSinkFactory sink);

// `endpoint` is "udp://HOST:PORT".
Result<std::unique_ptr<PoseSource>> OpenPoseSource(const std::string& endpoint);
Result<std::unique_ptr<PoseSink>> OpenPoseSink(const std::string& endpoint);

}  // namespace facecast::capture::live
