// Token-bucket rate limiting (PROTOCOL.md, "Rate limits").
//
// TokenBucket: `rate_per_s` tokens per second up to `burst`; each packet takes one token.
// SourceRateLimiter: a fixed table of buckets indexed by a keyed hash of the source address, sized
// at construction and never grown, so a flood of spoofed sources costs no memory. Two sources that
// hash to the same bucket share it (the table is large enough that this is rare, and it only ever
// makes the limit stricter).
//
// Thread-safety: none (one owner). Times are microseconds on any monotonic clock.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace facecast::protocol {

class TokenBucket {
 public:
  TokenBucket() = default;
  // Tokens are kept in millionths so that integer rates refill exactly.
  TokenBucket(double rate_per_s, double burst)
      : rate_per_s_(rate_per_s), burst_micro_(burst * 1e6), micro_tokens_(burst * 1e6) {}
  // Takes one token if there is one at `now_us`.
  bool Take(std::uint64_t now_us) {
    Refill(now_us);
    if (micro_tokens_ < 1e6) return false;
    micro_tokens_ -= 1e6;
    return true;
  }
  double tokens(std::uint64_t now_us) {
    Refill(now_us);
    return micro_tokens_ * 1e-6;
  }
  void Reset(std::uint64_t now_us) {
    micro_tokens_ = burst_micro_;
    last_us_ = now_us;
  }

 private:
  void Refill(std::uint64_t now_us) {
    if (now_us > last_us_) {
      micro_tokens_ = std::min(
          burst_micro_, micro_tokens_ + static_cast<double>(now_us - last_us_) * rate_per_s_);
      last_us_ = now_us;
    }
  }
  double rate_per_s_ = 0.0;
  double burst_micro_ = 0.0;
  double micro_tokens_ = 0.0;
  std::uint64_t last_us_ = 0;
};

class SourceRateLimiter {
 public:
  // `buckets` is rounded up to a power of two; `hash_key` should be random per process.
  SourceRateLimiter(std::size_t buckets, double rate_per_s, double burst, std::uint64_t hash_key);
  // `source` is any byte string naming the source (address + port).
  bool Allow(const std::uint8_t* source, std::size_t size, std::uint64_t now_us);
  std::size_t bucket_count() const { return buckets_.size(); }

 private:
  std::vector<TokenBucket> buckets_;
  std::uint64_t mask_;
  std::uint64_t key_;
};

}  // namespace facecast::protocol
