// The one monotonic clock of Facecast: std::chrono::steady_clock since its (unspecified) epoch, as
// whole microseconds or nanoseconds, or seconds as a double. Frame::capture_time_us, the server's
// relay timing and the client's Sample() all read NowUs(), so their times compare directly on one
// machine. Not wall-clock time: only differences mean anything.
#pragma once

#include <chrono>
#include <cstdint>

namespace facecast {

inline std::uint64_t NowUs() {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                        std::chrono::steady_clock::now().time_since_epoch())
                                        .count());
}

inline std::int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

inline double NowSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace facecast
