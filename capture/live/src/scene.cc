#include "facecast/capture/live/scene.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "facecast/shared/clock.h"
#include "facecast/shared/endpoint.h"
#include "facecast/shared/little_endian.h"

namespace facecast::capture::live {
namespace {

template <typename T>
void Put(std::uint8_t* at, T value) {
  StoreLittleEndian(value, at);
}
template <typename T>
T Get(const std::uint8_t* at) {
  return LoadLittleEndian<T>(at);
}

Result<sockaddr_in> Resolve(const std::string& host, std::uint16_t port) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  if (inet_pton(AF_INET, host.c_str(), &address.sin_addr) != 1) {
    return Status::Error("'" + host + "' is not a numeric IPv4 address");
  }
  return address;
}

}  // namespace

void EncodeScene(const SceneDatagram& scene, std::span<std::uint8_t, kSceneDatagramSize> out) {
  std::uint8_t* p = out.data();
  std::memcpy(p, "FCSC", 4);
  p[4] = 1;
  p[5] = p[6] = p[7] = 0;
  Put<std::uint32_t>(p + 8, scene.sequence);
  Put<std::uint64_t>(p + 12, scene.time_us);
  for (int c = 0; c < kChannelCount; ++c) Put<float>(p + 20 + 4 * c, scene.weights[c]);
  for (int i = 0; i < 3; ++i) Put<float>(p + 132 + 4 * i, scene.head.position_m[i]);
  for (int i = 0; i < 4; ++i) Put<float>(p + 144 + 4 * i, scene.head.rotation_wxyz[i]);
}

const char* DecodeScene(std::span<const std::uint8_t> bytes, SceneDatagram* out) {
  if (bytes.size() != kSceneDatagramSize) return "wrong size";
  const std::uint8_t* p = bytes.data();
  if (std::memcmp(p, "FCSC", 4) != 0) return "bad magic";
  if (p[4] != 1) return "bad version";
  if (p[5] != 0 || p[6] != 0 || p[7] != 0) return "reserved bytes not 0";
  SceneDatagram s;
  s.sequence = Get<std::uint32_t>(p + 8);
  s.time_us = Get<std::uint64_t>(p + 12);
  for (int c = 0; c < kChannelCount; ++c) {
    const float w = Get<float>(p + 20 + 4 * c);
    if (!(w >= 0.0f && w <= 1.0f)) return "weight outside [0, 1]";
    s.weights[c] = w;
  }
  for (int i = 0; i < 3; ++i) {
    s.head.position_m[i] = Get<float>(p + 132 + 4 * i);
    if (!std::isfinite(s.head.position_m[i])) return "head position not finite";
  }
  double norm = 0;
  for (int i = 0; i < 4; ++i) {
    s.head.rotation_wxyz[i] = Get<float>(p + 144 + 4 * i);
    norm += double(s.head.rotation_wxyz[i]) * s.head.rotation_wxyz[i];
  }
  if (!(std::abs(std::sqrt(norm) - 1.0) <= 1e-3)) return "head rotation not a unit quaternion";
  *out = s;
  return nullptr;
}

Result<std::unique_ptr<SceneReceiver>> SceneReceiver::Open(const std::string& host,
                                                           std::uint16_t port) {
  Result<sockaddr_in> address = Resolve(host, port);
  if (!address.ok()) return address.status();
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Status::Error(std::string("scene stream: socket: ") + std::strerror(errno));
  if (bind(fd, reinterpret_cast<const sockaddr*>(&*address), sizeof(sockaddr_in)) != 0) {
    const int e = errno;
    close(fd);
    return Status::Error("scene stream: cannot listen on " + host + ":" + std::to_string(port) +
                         ": " + std::strerror(e));
  }
  // Each datagram's arrival time (CLOCK_REALTIME; Receive maps it onto the steady clock).
  const int on = 1;
  setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on);
  sockaddr_in bound{};
  socklen_t length = sizeof bound;
  getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &length);
  return std::unique_ptr<SceneReceiver>(new SceneReceiver(fd, ntohs(bound.sin_port)));
}

SceneReceiver::~SceneReceiver() { close(fd_); }

bool SceneReceiver::Receive(std::chrono::milliseconds timeout, SceneDatagram* out,
                            std::int64_t* arrival_ns) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(std::max<long long>(0, left.count()))) <= 0) return false;
    std::uint8_t buffer[kSceneDatagramSize + 1];
    iovec io{buffer, sizeof buffer};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec))];
    msghdr message{};
    message.msg_iov = &io;
    message.msg_iovlen = 1;
    message.msg_control = control;
    message.msg_controllen = sizeof control;
    const ssize_t n = recvmsg(fd_, &message, MSG_DONTWAIT);
    if (n < 0) continue;
    if (DecodeScene({buffer, static_cast<std::size_t>(n)}, out) != nullptr) {
      ++malformed_;
      continue;
    }
    if (arrival_ns != nullptr) {
      // The kernel stamps CLOCK_REALTIME: how long ago that was, taken from the steady clock now.
      const std::int64_t now = NowNs();
      *arrival_ns = now;
      for (cmsghdr* c = CMSG_FIRSTHDR(&message); c != nullptr; c = CMSG_NXTHDR(&message, c)) {
        if (c->cmsg_level != SOL_SOCKET || c->cmsg_type != SCM_TIMESTAMPNS) continue;
        timespec stamp{}, real{};
        std::memcpy(&stamp, CMSG_DATA(c), sizeof stamp);
        clock_gettime(CLOCK_REALTIME, &real);
        const std::int64_t ago =
            (real.tv_sec - stamp.tv_sec) * 1000000000LL + (real.tv_nsec - stamp.tv_nsec);
        // A wall clock stepped meanwhile: the read time is the best left.
        if (ago >= 0 && ago < 60 * 1000000000LL) *arrival_ns = now - ago;
      }
    }
    return true;
  }
}

Result<std::unique_ptr<SceneSender>> SceneSender::Open(const std::string& destination) {
  Result<Endpoint> endpoint = ParseHostPort(destination);
  if (!endpoint.ok()) return endpoint.status();
  if (endpoint->ipv6)
    return Status::Error("the scene stream is IPv4 only, got '" + destination + "'");
  Result<sockaddr_in> address = Resolve(endpoint->host, endpoint->port);
  if (!address.ok()) return address.status();
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Status::Error(std::string("scene stream: socket: ") + std::strerror(errno));
  if (connect(fd, reinterpret_cast<const sockaddr*>(&*address), sizeof(sockaddr_in)) != 0) {
    const int e = errno;
    close(fd);
    return Status::Error("scene stream: cannot send to " + destination + ": " + std::strerror(e));
  }
  return std::unique_ptr<SceneSender>(new SceneSender(fd));
}

SceneSender::~SceneSender() { close(fd_); }

Status SceneSender::Send(std::uint64_t time_us, const std::array<float, kChannelCount>& weights,
                         const HeadPose& head) {
  SceneDatagram scene;
  scene.sequence = next_++;
  scene.time_us = time_us;
  scene.weights = weights;
  scene.head = head;
  std::uint8_t bytes[kSceneDatagramSize];
  EncodeScene(scene, std::span<std::uint8_t, kSceneDatagramSize>(bytes));
  // A refused send (nobody listening yet on loopback) is not an error for a stream.
  if (send(fd_, bytes, sizeof bytes, 0) < 0 && errno != ECONNREFUSED) {
    return Status::Error(std::string("scene stream: send: ") + std::strerror(errno));
  }
  return Status::Ok();
}

}  // namespace facecast::capture::live
