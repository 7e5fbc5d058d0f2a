// Why the protocol library rejected bytes: the one error type every read in facecast::protocol
// returns (kNone: accepted). The server and the client count each reason they meet
// (facecast_dropped_total{reason=...} on the server, EngineStats::dropped_by_reason in the client).
#pragma once

#include <cstdint>

namespace facecast::protocol {

enum class DropReason : std::uint8_t {
  kNone = 0,
  kTooSmall,
  kTooLarge,
  kBadPrefix,  // Unknown type, bad sequence-byte count, wrong direction.
  kBadSize,    // A handshake packet of the wrong size.
  kBadVersion,
  kTokenExpired,
  kTokenInvalid,      // The private token did not open: forged, altered, or another key.
  kChallengeInvalid,  // The challenge token did not open for this address, or expired.
  kUnknownConnection,
  kDecryptFailed,
  kReplayed,
  kRateLimited,
  kMalformed,  // Opened fine but the plaintext does not parse.
  kServerFull,
  kSendFailed,
  kForbidden,   // Authenticated but not allowed: a subscribe-only member publishing a frame.
  kUnexpected,  // Well-formed but not expected in this state (a client's Challenge while
                // connected).
};
inline constexpr int kDropReasonCount = 18;
static_assert(static_cast<int>(DropReason::kUnexpected) == kDropReasonCount - 1);
const char* ToString(DropReason reason);
// The one error type of every read in this library: kNone when the bytes were accepted.
inline bool Ok(DropReason reason) { return reason == DropReason::kNone; }

}  // namespace facecast::protocol
