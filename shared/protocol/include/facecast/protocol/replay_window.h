// Replay protection for one direction of one connection (PROTOCOL.md, "Replay window").
//
// Accepts each sequence number at most once, and only if it is newer than (highest seen - 255).
// Call Check() before decrypting (cheap rejection) and Accept() only after the packet
// authenticated, so forged packets cannot move the window.
//
// Thread-safety: none (one owner).
#pragma once

#include <array>
#include <cstdint>

namespace facecast::protocol {

class ReplayWindow {
 public:
  static constexpr std::uint64_t kSize = 256;

  void Reset() { *this = ReplayWindow(); }
  // True when `sequence` could still be accepted.
  bool Check(std::uint64_t sequence) const {
    if (!any_) return true;
    if (sequence > highest_) return true;
    if (highest_ - sequence >= kSize) return false;
    return !Test(sequence);
  }
  // Records `sequence`; returns false (and changes nothing) when Check() would have said no.
  bool Accept(std::uint64_t sequence) {
    if (!Check(sequence)) return false;
    if (!any_ || sequence > highest_) {
      const std::uint64_t shift = any_ ? sequence - highest_ : kSize;
      if (shift >= kSize) {
        bits_.fill(0);
      } else {
        for (std::uint64_t s = highest_ + 1; s <= sequence; ++s) Clear(s);
      }
      highest_ = sequence;
      any_ = true;
    }
    Set(sequence);
    return true;
  }
  std::uint64_t highest() const { return highest_; }

 private:
  bool Test(std::uint64_t s) const { return (bits_[(s % kSize) / 64] >> (s % 64)) & 1u; }
  void Set(std::uint64_t s) { bits_[(s % kSize) / 64] |= std::uint64_t{1} << (s % 64); }
  void Clear(std::uint64_t s) { bits_[(s % kSize) / 64] &= ~(std::uint64_t{1} << (s % 64)); }

  std::array<std::uint64_t, kSize / 64> bits_{};
  std::uint64_t highest_ = 0;
  bool any_ = false;
};

}  // namespace facecast::protocol
