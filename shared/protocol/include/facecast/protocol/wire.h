// The Facecast wire format (shared/PROTOCOL.md documents it to the byte; keep the two in step).
//
// Every datagram starts with a prefix byte: the low 4 bits are the PacketType, the high 4 bits the
// number of sequence bytes (1..8) for encrypted packets and 0 for the three handshake packets.
// Encrypted packets are  prefix | [connection id u16, client->server only] | sequence (LE, minimal
// bytes) | ChaCha20-Poly1305-IETF ciphertext | 16-byte tag, with nonce = sequence (u64 LE) | 0000
// and associated data = protocol id (u64 LE) | the header bytes.
//
// The handshake packets, the header and the AEAD framing are fixed layouts (their sizes are what
// enforces "no amplification" and the stateless challenge). The plaintexts of the encrypted control
// packets (Welcome, Control, Keepalive, Disconnect, and Denied inside its fixed framing) are the
// protobuf messages of shared/proto/transport.proto, written and parsed by a PlaintextCodec.
//
// Each packet kind has one Write and one Read function, both bounds-checked; Read never trusts
// input and validates every field after parsing. Thread-safety: free functions on caller-owned
// data; a PlaintextCodec belongs to one thread.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>

#include "facecast/protocol/token.h"
#include "facecast/shared/frame_codec.h"

namespace facecast::protocol {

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
inline constexpr int kPacketTypeCount = 9;  // Types are 0..kPacketTypeCount-1.
static_assert(static_cast<int>(PacketType::kDisconnect) == kPacketTypeCount - 1);

inline constexpr std::size_t kMaxDatagramBytes = 1200;
inline constexpr std::size_t kConnectionRequestBytes = 256;
// Challenge and ChallengeResponse come in the layout of the token they answer (TokenLayout): layout
// 2 also carries the session name (+ 64 bytes), layout 1 is the older 161-byte packet.
inline constexpr std::size_t kChallengePlainBytesV1 = 120;
inline constexpr std::size_t kChallengePlainBytes =
    kChallengePlainBytesV1 + 1 + kMaxSessionNameBytes;
inline constexpr std::size_t kSealedChallengeBytesV1 =
    kChallengePlainBytesV1 + kAeadTagBytes;                                                 // 136
inline constexpr std::size_t kSealedChallengeBytes = kChallengePlainBytes + kAeadTagBytes;  // 200
inline constexpr std::size_t kChallengeBytesV1 = 1 + kTokenNonceBytes + kSealedChallengeBytesV1;
inline constexpr std::size_t kChallengeBytes = 1 + kTokenNonceBytes + kSealedChallengeBytes;  // 225
inline constexpr std::size_t kChallengeResponseBytes = kChallengeBytes;
static_assert(kChallengeBytesV1 == 161 && kChallengeBytes == 225);
std::size_t ChallengeBytes(TokenLayout layout);  // 161 or 225
// Denied: prefix | nonce (24) | sealed Denied message | tag. Facecast writes a 2-byte message (43
// bytes in all); readers accept messages up to kMaxDeniedPlainBytes (later versions may add
// fields). Either way far below the 256-byte ConnectionRequest it answers.
inline constexpr std::size_t kDeniedFramingBytes = 1 + kTokenNonceBytes + kAeadTagBytes;  // 41
inline constexpr std::size_t kDeniedBytes = kDeniedFramingBytes + 2;                      // 43
inline constexpr std::size_t kMaxDeniedPlainBytes = 23;
inline constexpr std::size_t kMaxDeniedBytes = kDeniedFramingBytes + kMaxDeniedPlainBytes;  // 64
inline constexpr std::size_t kMaxEncryptedHeaderBytes = 1 + 2 + 8;
// The frame payload (facecast::EncodeFrame) travels c->s as is and s->c after a 1-byte source slot.
inline constexpr std::size_t kMaxFramePayload = facecast::kMaxFramePayloadBytes;
// A whole frame datagram stays within 96 bytes while the sequence fits 4 bytes client -> server
// (2^32 packets: 1.5 years at 90 Hz) and 5 bytes server -> client (2^40 packets).
inline constexpr std::size_t kFrameDatagramBound = 96;
static_assert(1 + 2 + 4 + kMaxFramePayload + kAeadTagBytes <= kFrameDatagramBound);
static_assert(1 + 5 + 1 + kMaxFramePayload + kAeadTagBytes <= kFrameDatagramBound);

// --- little-endian helpers
// --------------------------------------------------------------------------
inline void PutU16(std::uint8_t* p, std::uint16_t v) {
  p[0] = v & 0xff;
  p[1] = v >> 8;
}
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

// Parsed prefix + header of any datagram.
struct Header {
  PacketType type = PacketType::kConnectionRequest;
  int sequence_bytes = 0;           // 0 for handshake packets.
  std::uint16_t connection_id = 0;  // Client -> server encrypted packets only.
  std::uint64_t sequence = 0;
  std::size_t header_bytes = 0;  // Where the ciphertext starts.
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

// --- handshake packets
// ------------------------------------------------------------------------------
struct ConnectionRequest {
  std::uint64_t expire_unix_s = 0;
  TokenNonce token_nonce{};
  SealedPrivateToken sealed_token{};
  Salt client_salt{};
};
std::size_t WriteConnectionRequest(const ConnectionRequest& request, std::span<std::uint8_t> out);
DropReason ReadConnectionRequest(std::span<const std::uint8_t> datagram, ConnectionRequest* out);

// What the server remembers about a client between challenge and response: nothing but this token,
// sealed with a key only that server process knows and bound to the client's address. Its layout is
// token.layout.
struct ChallengeToken {
  PrivateToken token;
  std::uint64_t token_expire_unix_s = 0;
  std::uint64_t issued_us = 0;  // Server clock.
  Salt client_salt{};
};
using ChallengeNonce = TokenNonce;
// The sealed challenge token as it travels: its layout says how many of `bytes` it uses.
struct SealedChallenge {
  TokenLayout layout = TokenLayout::kV2;
  std::array<std::uint8_t, kSealedChallengeBytes> bytes{};
  std::size_t size() const;  // 136 or 200
  std::span<const std::uint8_t> span() const { return {bytes.data(), size()}; }
  std::span<std::uint8_t> span() { return {bytes.data(), size()}; }
};
// Address binding: 16-byte IPv6 (IPv4 mapped) + port (BE) = 18 bytes.
using AddressBytes = std::array<std::uint8_t, 18>;

std::size_t WriteChallenge(const ChallengeToken& challenge, const ChallengeNonce& nonce,
                           const Key& challenge_key, const AddressBytes& client,
                           std::span<std::uint8_t> out);
// Reads a Challenge (server -> client) or a ChallengeResponse (client -> server): both carry the
// nonce and the sealed challenge unchanged; the client cannot open it. The size gives the layout
// (161 bytes: 1, 225: 2); any other size is kBadSize.
DropReason ReadChallengeBytes(std::span<const std::uint8_t> datagram, PacketType expected,
                              ChallengeNonce* nonce, SealedChallenge* sealed);
// The response is the challenge's size (its layout).
std::size_t WriteChallengeResponse(const ChallengeNonce& nonce, const SealedChallenge& sealed,
                                   std::span<std::uint8_t> out);
// kChallengeInvalid when the sealed token does not open for this key and address.
DropReason OpenChallenge(const ChallengeNonce& nonce, const SealedChallenge& sealed,
                         const Key& challenge_key, const AddressBytes& client, ChallengeToken* out);

enum class DenyReason : std::uint8_t {
  kTokenExpired = 1,
  kSessionFull = 2,
  kServerFull = 3,
};
inline constexpr int kDenyReasonCount = 3;  // Values 1..kDenyReasonCount.
static_assert(static_cast<int>(DenyReason::kServerFull) == kDenyReasonCount);

// The per-connection packet keys: BLAKE2b-256 keyed with the token key over a label, the client
// salt and the challenge nonce, so every connection has fresh keys and sequence numbers can restart
// at 1 (also after a server restart) without ever reusing a nonce under a key.
struct ConnectionKeys {
  Key client_to_server{};
  Key server_to_client{};
};
ConnectionKeys DeriveConnectionKeys(const Key& c2s_token_key, const Key& s2c_token_key,
                                    const Salt& client_salt, const ChallengeNonce& nonce);

// --- encrypted payloads (protobuf messages of shared/proto/transport.proto)
// -------------------------
struct Welcome {
  std::uint16_t connection_id = 0;
  std::uint8_t slot = 0;  // This client's slot in its session (0..max_participants-1).
  std::uint8_t max_participants = 0;
  std::uint32_t timeout_ms = 0;
  std::uint32_t heartbeat_ms = 0;
  std::uint64_t server_time_us = 0;
};
// Largest encoding of each message (every field at its maximum); give Write at least this much.
inline constexpr std::size_t kMaxWelcomeBytes =
    34;  // >= 4 + 3 + 3 + 6 + 6 + 11 (tag + varint each)
inline constexpr std::uint32_t kMaxTimeoutMs = 3'600'000;
// No amplification with protobuf plaintexts either: the answers to handshake packets stay smaller.
static_assert(kMaxDeniedBytes <= kConnectionRequestBytes);
static_assert(kChallengeBytes <= kConnectionRequestBytes);
static_assert(kMaxEncryptedHeaderBytes + kMaxWelcomeBytes + kAeadTagBytes <=
              kChallengeResponseBytes);

enum class RosterKind : std::uint8_t { kJoin = 1, kLeave = 2, kTimeout = 3 };
inline constexpr int kRosterKindCount = 3;  // Values 1..kRosterKindCount.
static_assert(static_cast<int>(RosterKind::kTimeout) == kRosterKindCount);
struct RosterMessage {
  RosterKind kind = RosterKind::kJoin;
  std::uint8_t slot = 0;
  Role role = Role::kPublish;
  std::uint32_t participant_id = 0;
};
inline constexpr int kMaxControlMessagesPerPacket = 16;
// One entry: kind 2 + slot 3 + role 2 + participant id 6, plus its tag and length 2.
inline constexpr std::size_t kMaxRosterEntryBytes = 15;
inline constexpr std::size_t kMaxControlBytes =
    4 + kMaxControlMessagesPerPacket * kMaxRosterEntryBytes;  // 244
// A parsed Control packet: messages[k] has control id first_id + k (mod 2^16).
struct ControlPacket {
  std::uint16_t first_id = 0;
  int count = 0;
  std::array<RosterMessage, kMaxControlMessagesPerPacket> messages{};
};

// Keepalive: the clock ping and control ack (c->s) and the pong or idle heartbeat (s->c).
struct ClientKeepalive {
  std::uint64_t client_time_us = 0;
  std::uint16_t next_control_id = 0;  // Acks every control id before it.
};
struct ServerKeepalive {
  std::uint64_t echoed_client_time_us = 0;  // 0 for an unprompted heartbeat.
  std::uint64_t server_time_us = 0;
};
inline constexpr std::size_t kMaxClientKeepaliveBytes = 1 + 10 + 1 + 3;             // 15
inline constexpr std::size_t kMaxServerKeepaliveBytes = std::size_t{2} * (1 + 10);  // 22

enum class DisconnectReason : std::uint8_t {
  kClientLeft = 1,
  kServerStopping = 2,
  kTimedOut = 3,
  kReplaced = 4,  // The same participant connected again from elsewhere.
  kMove = 5,      // The server is draining: get a new token (it names another server) and go there.
};
inline constexpr int kDisconnectReasonCount = 5;  // Values 1..kDisconnectReasonCount.
static_assert(static_cast<int>(DisconnectReason::kMove) == kDisconnectReasonCount);
inline constexpr std::size_t kMaxDisconnectBytes = 2;

// Writes and reads the protobuf plaintexts. It owns one reusable message object per kind, so after
// the first use of each kind (the Control message's entries grow to their count once) writing and
// reading allocate nothing, as long as the input has no unknown fields (libprotobuf keeps those,
// which allocates; Facecast's writers never send any). Every Read parses with bounds (the span
// only), validates every field (ranges, enum values, counts) and returns kMalformed, touching
// nothing useful, when the plaintext is not a valid message (ReadDenied: kBadSize, kBadPrefix or
// kDecryptFailed for its framing); kNone when it is. Write FACECAST_CHECKs that `out` holds the
// kMax*Bytes of its message and returns the bytes written.
class PlaintextCodec {
 public:
  PlaintextCodec();
  ~PlaintextCodec();
  PlaintextCodec(const PlaintextCodec&) = delete;
  PlaintextCodec& operator=(const PlaintextCodec&) = delete;

  std::size_t WriteWelcome(const Welcome& w, std::span<std::uint8_t> out);
  DropReason ReadWelcome(std::span<const std::uint8_t> in, Welcome* out);

  // `messages`: 1..kMaxControlMessagesPerPacket.
  std::size_t WriteControl(std::uint16_t first_id, std::span<const RosterMessage> messages,
                           std::span<std::uint8_t> out);
  // Rejects a packet of 0 or more than kMaxControlMessagesPerPacket entries (counted before
  // parsing, so garbage cannot make it allocate entries), any entry of an unknown kind or role,
  // participant id 0, or a slot >= max_slots (the Welcome's max_participants).
  DropReason ReadControl(std::span<const std::uint8_t> in, int max_slots, ControlPacket* out);

  std::size_t WriteClientKeepalive(const ClientKeepalive& k, std::span<std::uint8_t> out);
  DropReason ReadClientKeepalive(std::span<const std::uint8_t> in, ClientKeepalive* out);
  std::size_t WriteServerKeepalive(const ServerKeepalive& k, std::span<std::uint8_t> out);
  DropReason ReadServerKeepalive(std::span<const std::uint8_t> in, ServerKeepalive* out);

  std::size_t WriteDisconnect(DisconnectReason reason, std::span<std::uint8_t> out);
  DropReason ReadDisconnect(std::span<const std::uint8_t> in, DisconnectReason* out);

  // The whole Denied datagram (fixed framing around the protobuf Denied message), sealed under the
  // token's server-to-client key; `out` needs kDeniedBytes.
  std::size_t WriteDenied(DenyReason reason, const TokenNonce& nonce, const Key& s2c_token_key,
                          std::span<std::uint8_t> out);
  DropReason ReadDenied(std::span<const std::uint8_t> datagram, const Key& s2c_token_key,
                        DenyReason* out);

 private:
  struct Messages;
  std::unique_ptr<Messages> m_;
};

// AddressBytes for an IPv4 (mapped) or IPv6 address and port.
AddressBytes MakeAddressBytes(std::span<const std::uint8_t> ip, bool is_v4, std::uint16_t port);

}  // namespace facecast::protocol
