// The scene stream: how `facecast-capture simulate --live` serves the synthetic camera to
// `facecast-capture run --rgbd synthetic:SEED@HOST:PORT`. The simulator does not send images
// (320x240 RGB-D is 384 kB a frame); it sends what the simulated person does, and `run` renders
// that person (avatar SEED) itself with the synthetic camera, so both processes show the same face.
//
// One UDP datagram per camera frame (30 Hz), little-endian, exactly 160 bytes:
//   0   4  magic "FCSC"
//   4   1  version (1)
//   5   3  reserved (0)
//   8   4  sequence number, +1 per frame, wrapping
//  12   8  time, microseconds on the simulator's performance clock (the strain datagram's clock)
//  20 112  28 float32 weights in kChannels order, each in [0, 1]
// 132  12  head position, float32 x, y, z (metres)
// 144  16  head rotation, float32 w, x, y, z (unit quaternion)
// Anything else (size, magic, version, reserved bytes, a weight outside [0, 1] or not finite, a
// quaternion whose norm is not 1 ± 1e-3) is rejected and counted, never trusted.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "facecast/shared/frame.h"
#include "facecast/shared/status.h"

namespace facecast::capture::live {

inline constexpr std::size_t kSceneDatagramSize = 160;

struct SceneDatagram {
  std::uint32_t sequence = 0;
  std::uint64_t time_us = 0;
  std::array<float, kChannelCount> weights{};
  HeadPose head;
};

void EncodeScene(const SceneDatagram& scene, std::span<std::uint8_t, kSceneDatagramSize> out);
// A short reason on failure ("wrong size", "bad magic", ...), nullptr when valid.
const char* DecodeScene(std::span<const std::uint8_t> bytes, SceneDatagram* out);

// Binds HOST:PORT (port 0: ephemeral) and receives scene datagrams. One thread owns it.
class SceneReceiver {
 public:
  static Result<std::unique_ptr<SceneReceiver>> Open(const std::string& host, std::uint16_t port);
  ~SceneReceiver();
  std::uint16_t port() const { return port_; }
  // Allocation-free. `arrival_ns` (when not null): when the datagram arrived, on the steady clock
  // (NowNs), from the kernel's receive timestamp: the moment the scene was what it shows, however
  // long it then waited in the socket (a camera thread busy rendering or tracking).
  bool Receive(std::chrono::milliseconds timeout, SceneDatagram* out,
               std::int64_t* arrival_ns = nullptr);
  std::uint64_t malformed() const { return malformed_; }

 private:
  SceneReceiver(int fd, std::uint16_t port) : fd_(fd), port_(port) {}
  int fd_;
  std::uint16_t port_;
  std::uint64_t malformed_ = 0;
};

class SceneSender {
 public:
  static Result<std::unique_ptr<SceneSender>> Open(const std::string& destination);  // HOST:PORT
  ~SceneSender();
  Status Send(std::uint64_t time_us, const std::array<float, kChannelCount>& weights,
              const HeadPose& head);

 private:
  explicit SceneSender(int fd) : fd_(fd) {}
  int fd_;
  std::uint32_t next_ = 0;
};

}  // namespace facecast::capture::live
