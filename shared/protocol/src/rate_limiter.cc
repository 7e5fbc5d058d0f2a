#include "facecast/protocol/rate_limiter.h"

#include <sodium.h>

#include <bit>

#include "facecast/shared/status.h"

namespace facecast::protocol {

SourceRateLimiter::SourceRateLimiter(std::size_t buckets, double rate_per_s, double burst,
                                     std::uint64_t hash_key)
    : buckets_(std::bit_ceil(std::max<std::size_t>(buckets, 1)), TokenBucket(rate_per_s, burst)),
      mask_(buckets_.size() - 1),
      key_(hash_key) {}

bool SourceRateLimiter::Allow(const std::uint8_t* source, std::size_t size, std::uint64_t now_us) {
  // SipHash-2-4 keyed per process: a remote party cannot aim many sources at one bucket.
  unsigned char key[crypto_shorthash_KEYBYTES] = {};
  for (int i = 0; i < 8; ++i) key[i] = static_cast<unsigned char>(key_ >> (8 * i));
  unsigned char hash[crypto_shorthash_BYTES];
  crypto_shorthash(hash, source, size, key);
  std::uint64_t h = 0;
  for (int i = 0; i < 8; ++i) h |= static_cast<std::uint64_t>(hash[i]) << (8 * i);
  return buckets_[h & mask_].Take(now_us);
}

}  // namespace facecast::protocol
