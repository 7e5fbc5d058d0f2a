// The Facecast wire format (shared/PROTOCOL.md documents it to the byte; keep the two in step).
//
// Every datagram starts with a prefix byte: the low 4 bits are the PacketType, the high 4 bits the
// number of sequence bytes (1..8) for encrypted packets and 0 for the three handshake packets.
// Encrypted packets are  prefix | [connection id u16, client->server only] | sequence (LE, minimal
// bytes) | ChaCha20-Poly1305-IETF ciphertext | 16-byte tag, with nonce = sequence (u64 LE) | 0000 and
// associated data = protocol id (u64 LE) | the header bytes.
//
// Each packet kind has one Write and one Read function, both bounds-checked; Read never trusts input.
// Thread-safety: free functions on caller-owned data.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "facecast/server/token.h"
#include "facecast/shared/frame_codec.h"

namespace facecast::net {

enum class PacketType : std::uint8_t {
  kConnectionRequest = 0,  // client -> server, plaintext, exactly kConnectionRequestBytes
  kChallenge = 1,          // server -> client, plaintext
  kChallengeResponse = 2,  // client -> server, plaintext
  kDenied = 3,             // server -> client, XChaCha20-Poly1305 with the token's s2c key
  kWelcome = 4,            // server -> client, encrypted
  kFrame = 5,              // both, encrypted, unreliable
  kControl = 6,            // server -> client, encrypted, reliable roster messages
  kKeepalive = 7,          // both, encrypted: ping (c->s) / pong and idle heartbeat (s->c)
  kDisconnect = 8,         // both, encrypted
};
inline constexpr int kPacketTypeCount = 9;

inline constexpr std::size_t kMaxDatagramBytes = 1200;
inline constexpr std::size_t kConnectionRequestBytes = 256;
inline constexpr std::size_t kChallengePlainBytes = 120;
inline constexpr std::size_t kSealedChallengeBytes = kChallengePlainBytes + kAeadTagBytes;  // 136
inline constexpr std::size_t kChallengeBytes = 1 + kTokenNonceBytes + kSealedChallengeBytes;  // 161
inline constexpr std::size_t kChallengeResponseBytes = kChallengeBytes;
inline constexpr std::size_t kDeniedBytes = 1 + kTokenNonceBytes + 1 + kAeadTagBytes;  // 42
inline constexpr std::size_t kMaxEncryptedHeaderBytes = 1 + 2 + 8;
// The frame payload (facecast::EncodeFrame) travels c->s as is and s->c after a 1-byte source slot.
inline constexpr std::size_t kMaxFramePayload = facecast::kMaxFramePayloadBytes;
// A whole frame datagram stays within 96 bytes while the sequence fits 4 bytes client -> server
// (2^32 packets: 1.5 years at 90 Hz) and 5 bytes server -> client (2^40 packets).
inline constexpr std::size_t kFrameDatagramBound = 96;
static_assert(1 + 2 + 4 + kMaxFramePayload + kAeadTagBytes <= kFrameDatagramBound);
static_assert(1 + 5 + 1 + kMaxFramePayload + kAeadTagBytes <= kFrameDatagramBound);

// --- little-endian helpers --------------------------------------------------------------------------
inline void PutU16(std::uint8_t* p, std::uint16_t v) { p[0] = v & 0xff; p[1] = v >> 8; }
inline void PutU32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
inline void PutU64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
inline std::uint16_t GetU16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
inline std::uint32_t GetU32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
inline std::uint64_t GetU64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

// Why a datagram was dropped; each has a counter on the server.
enum class DropReason : std::uint8_t {
  kNone = 0,
  kTooSmall,
  kTooLarge,
  kBadPrefix,        // Unknown type, bad sequence-byte count, wrong direction.
  kBadSize,          // A handshake packet of the wrong size.
  kBadVersion,
  kTokenExpired,
  kTokenInvalid,     // The private token did not open: forged, altered, or another key.
  kChallengeInvalid, // The challenge token did not open for this address, or expired.
  kUnknownConnection,
  kDecryptFailed,
  kReplayed,
  kRateLimited,
  kMalformed,        // Opened fine but the plaintext does not parse.
  kServerFull,
  kSendFailed,
  kForbidden,        // Authenticated but not allowed: a subscribe-only member publishing a frame.
};
inline constexpr int kDropReasonCount = 17;
const char* ToString(DropReason reason);

// Parsed prefix + header of any datagram.
struct Header {
  PacketType type = PacketType::kConnectionRequest;
  int sequence_bytes = 0;          // 0 for handshake packets.
  std::uint16_t connection_id = 0; // Client -> server encrypted packets only.
  std::uint64_t sequence = 0;
  std::size_t header_bytes = 0;    // Where the ciphertext starts.
};

int SequenceBytes(std::uint64_t sequence);  // 1..8

// Reads the header of a datagram of `direction_client_to_server`. kNone on success.
DropReason ReadHeader(std::span<const std::uint8_t> datagram, bool client_to_server, Header* out);

// Writes an encrypted packet into `out` (give it kMaxDatagramBytes) and returns its size.
// `connection_id` is written only when `client_to_server`.
std::size_t WriteEncrypted(PacketType type, bool client_to_server, std::uint16_t connection_id,
                           std::uint64_t sequence, std::span<const std::uint8_t> plaintext,
                           const Key& key, std::span<std::uint8_t> out);
// Decrypts the payload of a datagram whose header was read by ReadHeader into `plaintext` (at least
// datagram.size() bytes). Returns the plaintext size, or -1 when the tag does not verify.
int OpenEncrypted(std::span<const std::uint8_t> datagram, const Header& header, const Key& key,
                  std::span<std::uint8_t> plaintext);

// --- handshake packets ------------------------------------------------------------------------------
struct ConnectionRequest {
  std::uint64_t expire_unix_s = 0;
  TokenNonce token_nonce{};
  SealedPrivateToken sealed_token{};
  Salt client_salt{};
};
std::size_t WriteConnectionRequest(const ConnectionRequest& request, std::span<std::uint8_t> out);
DropReason ReadConnectionRequest(std::span<const std::uint8_t> datagram, ConnectionRequest* out);

// What the server remembers about a client between challenge and response: nothing but this token,
// sealed with a key only that server process knows and bound to the client's address.
struct ChallengeToken {
  PrivateToken token;
  std::uint64_t token_expire_unix_s = 0;
  std::uint64_t issued_us = 0;  // Server clock.
  Salt client_salt{};
};
using ChallengeNonce = TokenNonce;
// Address binding: 16-byte IPv6 (IPv4 mapped) + port (BE) = 18 bytes.
using AddressBytes = std::array<std::uint8_t, 18>;

std::size_t WriteChallenge(const ChallengeToken& challenge, const ChallengeNonce& nonce,
                           const Key& challenge_key, const AddressBytes& client,
                           std::span<std::uint8_t> out);
// Reads a Challenge (server -> client) or a ChallengeResponse (client -> server): both carry the
// nonce and the sealed challenge unchanged; the client cannot open it.
DropReason ReadChallengeBytes(std::span<const std::uint8_t> datagram, PacketType expected,
                              ChallengeNonce* nonce,
                              std::array<std::uint8_t, kSealedChallengeBytes>* sealed);
std::size_t WriteChallengeResponse(const ChallengeNonce& nonce,
                                   std::span<const std::uint8_t, kSealedChallengeBytes> sealed,
                                   std::span<std::uint8_t> out);
bool OpenChallenge(const ChallengeNonce& nonce,
                   std::span<const std::uint8_t, kSealedChallengeBytes> sealed,
                   const Key& challenge_key, const AddressBytes& client, ChallengeToken* out);

enum class DenyReason : std::uint8_t {
  kTokenExpired = 1,
  kSessionFull = 2,
  kServerFull = 3,
};
std::size_t WriteDenied(DenyReason reason, const TokenNonce& nonce, const Key& s2c_token_key,
                        std::span<std::uint8_t> out);
bool ReadDenied(std::span<const std::uint8_t> datagram, const Key& s2c_token_key, DenyReason* out);

// The per-connection packet keys: BLAKE2b-256 keyed with the token key over a label, the client salt
// and the challenge nonce, so every connection has fresh keys and sequence numbers can restart at 1
// (also after a server restart) without ever reusing a nonce under a key.
struct ConnectionKeys {
  Key client_to_server{};
  Key server_to_client{};
};
ConnectionKeys DeriveConnectionKeys(const Key& c2s_token_key, const Key& s2c_token_key,
                                    const Salt& client_salt, const ChallengeNonce& nonce);

// --- encrypted payloads -----------------------------------------------------------------------------
struct Welcome {
  std::uint16_t connection_id = 0;
  std::uint8_t slot = 0;  // This client's slot in its session (0..max_participants-1).
  std::uint8_t max_participants = 0;
  std::uint32_t timeout_ms = 0;
  std::uint32_t heartbeat_ms = 0;
  std::uint64_t server_time_us = 0;
};
inline constexpr std::size_t kWelcomeBytes = 20;
void WriteWelcome(const Welcome& w, std::span<std::uint8_t, kWelcomeBytes> out);
bool ReadWelcome(std::span<const std::uint8_t> in, Welcome* out);

enum class RosterKind : std::uint8_t { kJoin = 1, kLeave = 2, kTimeout = 3 };
struct RosterMessage {
  RosterKind kind = RosterKind::kJoin;
  std::uint8_t slot = 0;
  Role role = Role::kPublish;
  std::uint32_t participant_id = 0;
};
inline constexpr std::size_t kRosterMessageBytes = 8;
inline constexpr int kMaxControlMessagesPerPacket = 16;
// Control plaintext: first message id u16 | count u8 | count x 8-byte RosterMessage.
std::size_t WriteControl(std::uint16_t first_id, std::span<const RosterMessage> messages,
                         std::span<std::uint8_t> out);
// Calls `deliver(id, message)` for each message; false when malformed (nothing delivered then).
template <typename F>
bool ReadControl(std::span<const std::uint8_t> in, F&& deliver);
bool ParseRosterMessage(const std::uint8_t* p, RosterMessage* out);

// Keepalive plaintext. c->s: client time u64 | next expected control id u16 (10 bytes).
// s->c: echoed client time u64 | server time u64 (16 bytes); echoed time 0 for an idle heartbeat.
inline constexpr std::size_t kClientKeepaliveBytes = 10;
inline constexpr std::size_t kServerKeepaliveBytes = 16;

enum class DisconnectReason : std::uint8_t {
  kClientLeft = 1,
  kServerStopping = 2,
  kTimedOut = 3,
  kReplaced = 4,  // The same participant connected again from elsewhere.
};

// AddressBytes for an IPv4 (mapped) or IPv6 address and port.
AddressBytes MakeAddressBytes(std::span<const std::uint8_t> ip, bool is_v4, std::uint16_t port);

template <typename F>
bool ReadControl(std::span<const std::uint8_t> in, F&& deliver) {
  if (in.size() < 3) return false;
  const std::uint16_t first = GetU16(in.data());
  const std::size_t count = in[2];
  if (count == 0 || count > kMaxControlMessagesPerPacket) return false;
  if (in.size() != 3 + count * kRosterMessageBytes) return false;
  RosterMessage messages[kMaxControlMessagesPerPacket];
  for (std::size_t i = 0; i < count; ++i) {
    if (!ParseRosterMessage(in.data() + 3 + i * kRosterMessageBytes, &messages[i])) return false;
  }
  for (std::size_t i = 0; i < count; ++i) {
    deliver(static_cast<std::uint16_t>(first + i), messages[i]);
  }
  return true;
}

}  // namespace facecast::net
