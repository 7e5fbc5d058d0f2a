// Lock-free hand-over of the latest value between threads: one writer, any number of readers.
//
// A seqlock: the writer makes the sequence odd, copies the value in, makes it even again; a reader
// copies the value out and retries when the sequence was odd or changed meanwhile. The writer never
// waits, readers never block the writer, nothing allocates. T must be trivially copyable (the copy
// is done word by word through relaxed atomics, so a torn read is discarded, never undefined).
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace facecast::capture::live {

template <typename T>
class Seqlock {
  static_assert(std::is_trivially_copyable_v<T>, "Seqlock<T> needs a trivially copyable T");

 public:
  Seqlock() { Store(T{}); }

  // One writer thread only.
  void Store(const T& value) {
    const std::uint64_t s = sequence_.load(std::memory_order_relaxed);
    sequence_.store(s + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    Words w{};
    std::memcpy(w.data, &value, sizeof(T));
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(w.data[i], std::memory_order_relaxed);
    sequence_.store(s + 2, std::memory_order_release);
  }

  // Any thread. Returns the number of Store() calls the value comes from (0: the initial T{}).
  std::uint64_t Load(T* out) const {
    for (;;) {
      const std::uint64_t before = sequence_.load(std::memory_order_acquire);
      if (before & 1u) continue;
      Words w;
      for (std::size_t i = 0; i < kWords; ++i)
        w.data[i] = words_[i].load(std::memory_order_relaxed);
      std::atomic_thread_fence(std::memory_order_acquire);
      if (sequence_.load(std::memory_order_relaxed) == before) {
        std::memcpy(out, w.data, sizeof(T));
        return before / 2 - 1;  // The constructor's Store counts as none.
      }
    }
  }

  // Stores so far (not counting the constructor's), without reading the value.
  std::uint64_t version() const { return sequence_.load(std::memory_order_acquire) / 2 - 1; }

 private:
  static constexpr std::size_t kWords =
      (sizeof(T) + sizeof(std::uint64_t) - 1) / sizeof(std::uint64_t);
  struct Words {
    std::uint64_t data[kWords];
  };
  std::atomic<std::uint64_t> sequence_{0};
  std::atomic<std::uint64_t> words_[kWords];
};

}  // namespace facecast::capture::live

namespace facecast::capture::live {

// Wakes a waiting thread when a new value is there (Linux futex): the writer rings after a Store
// and never blocks (one syscall, skipped when nobody waits); the reader sleeps until the ring or a
// timeout instead of polling.
class Doorbell {
 public:
  std::uint32_t value() const { return count_.load(std::memory_order_acquire); }
  void Ring();
  // Returns when value() differs from `seen` or after `timeout` (or spuriously: check value()).
  void Wait(std::uint32_t seen, std::chrono::nanoseconds timeout);

 private:
  std::atomic<std::uint32_t> count_{0};
  std::atomic<std::uint32_t> waiters_{0};
};

}  // namespace facecast::capture::live
