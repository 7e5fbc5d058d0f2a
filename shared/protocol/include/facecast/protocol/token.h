// Keys and connect tokens (shared/PROTOCOL.md, "Keys" and "Connect token").
//
// A connect token is what a session host's back end hands a user: it says which server to reach,
// which session and participant id the user may join as, with which role, until when, and carries
// the two per-direction keys of the handshake. Its private part is sealed (XChaCha20-Poly1305) with
// the shared key that only token issuers and servers know, so a client can read the public part but
// can neither read nor alter the private part.
//
// Thread-safety: free functions on caller-owned data; safe from any thread once InitCrypto()
// returned.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

#include "facecast/protocol/drop_reason.h"
#include "facecast/shared/status.h"

namespace facecast::protocol {

inline constexpr std::size_t kKeyBytes = 32;
inline constexpr std::size_t kTokenNonceBytes = 24;  // XChaCha20-Poly1305 nonce.
inline constexpr std::size_t kAeadTagBytes = 16;
inline constexpr std::size_t kSaltBytes = 16;
using Key = std::array<std::uint8_t, kKeyBytes>;
using TokenNonce = std::array<std::uint8_t, kTokenNonceBytes>;
using Salt = std::array<std::uint8_t, kSaltBytes>;

// The protocol version: first 8 bytes of a connection request and part of every token's associated
// data. A server only accepts requests and tokens of its own version.
inline constexpr std::array<std::uint8_t, 8> kVersionInfo = {'F', 'C', 'A', 'S',
                                                             'T', '0', '0', '1'};
// Mixed into the associated data of every encrypted packet, so packets of another protocol never
// open.
inline constexpr std::uint64_t kProtocolId = 0x46414345'43415354ull;  // "FACECAST"

// Initialises libsodium; returns false only when the library cannot work on this machine. Every
// other function here FACECAST_CHECKs that it was called.
bool InitCrypto();

void RandomBytes(std::span<std::uint8_t> out);
Key RandomKey();
// 16 hex digits naming a key without revealing it (BLAKE2b of the key, first 8 bytes): a server's
// start-up line and facecast-token print it, so an operator can tell whether two keys are one.
std::string KeyFingerprint(const Key& key);

enum class Role : std::uint8_t { kPublish = 1, kSubscribe = 2 };
inline constexpr int kRoleCount = 2;  // Values 1..kRoleCount.
static_assert(static_cast<int>(Role::kSubscribe) == kRoleCount);
std::string_view ToString(Role role);
bool ParseRole(std::string_view word, Role* role);

// Key file: 64 lowercase hex characters (the 32-byte key) and a newline, readable by its owner
// only.
Status WriteKeyFile(const std::filesystem::path& path, const Key& key);
// Rejects files that the group or others may read, or that are not exactly one 32-byte hex key.
Result<Key> ReadKeyFile(const std::filesystem::path& path);

// The session id on the wire: the first 8 bytes (little-endian) of BLAKE2b-256(session name).
std::uint64_t SessionIdFromName(std::string_view name);

// The sealed part of a token: only the issuer and the servers can read it.
struct PrivateToken {
  std::uint64_t session_id = 0;
  std::uint32_t participant_id = 0;
  Role role = Role::kPublish;
  std::uint32_t timeout_s = 5;  // Connection timeout the server applies to this client.
  Key client_to_server_key{};
  Key server_to_client_key{};
};
inline constexpr std::size_t kPrivateTokenBytes = 96;
inline constexpr std::size_t kSealedPrivateTokenBytes = kPrivateTokenBytes + kAeadTagBytes;  // 112
using SealedPrivateToken = std::array<std::uint8_t, kSealedPrivateTokenBytes>;

// Associated data of the sealed private token: version info | protocol id | expire time (LE).
SealedPrivateToken SealPrivateToken(const PrivateToken& token, std::uint64_t expire_unix_s,
                                    const TokenNonce& nonce, const Key& shared_key);
// kTokenInvalid when the bytes were not sealed with `shared_key` for this expiry and nonce
// (forged, altered, or another version), or when the opened fields are invalid (role, participant
// id 0, timeout outside 1..3600).
DropReason OpenPrivateToken(std::span<const std::uint8_t, kSealedPrivateTokenBytes> sealed,
                            std::uint64_t expire_unix_s, const TokenNonce& nonce,
                            const Key& shared_key, PrivateToken* out);

// The whole token as the client holds it (the token file).
struct ConnectToken {
  std::uint64_t create_unix_s = 0;
  std::uint64_t expire_unix_s = 0;
  TokenNonce nonce{};
  SealedPrivateToken sealed{};
  // Public copies for the client: it needs the keys and timeout, and shows the rest.
  std::uint32_t timeout_s = 5;
  Key client_to_server_key{};
  Key server_to_client_key{};
  std::uint32_t participant_id = 0;
  Role role = Role::kPublish;
  std::string server_address;  // "HOST:PORT", at most 63 bytes.
  std::string session_name;    // At most 63 bytes.
};
inline constexpr std::size_t kConnectTokenBytes = 384;

struct TokenRequest {
  std::string server_address;  // HOST:PORT
  std::string session_name;
  std::uint32_t participant_id = 0;
  Role role = Role::kPublish;
  std::uint64_t ttl_s = 3600;
  std::uint32_t timeout_s = 5;
  bool IsValid(std::string* why) const;
};

// Issues a token that expires `ttl_s` after `now_unix_s`, with fresh random keys and nonce.
Result<ConnectToken> IssueToken(const TokenRequest& request, const Key& shared_key,
                                std::uint64_t now_unix_s);

// The token file: exactly kConnectTokenBytes bytes (PROTOCOL.md, "Connect token").
std::array<std::uint8_t, kConnectTokenBytes> SerializeToken(const ConnectToken& token);
Result<ConnectToken> ParseToken(std::span<const std::uint8_t> bytes);
Status WriteTokenFile(const std::filesystem::path& path, const ConnectToken& token);
Result<ConnectToken> ReadTokenFile(const std::filesystem::path& path);

std::uint64_t UnixNowSeconds();

}  // namespace facecast::protocol
