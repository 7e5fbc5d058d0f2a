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
#include <vector>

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

// Token layouts (PROTOCOL.md, "Connect token"): which private token a token file, a
// ConnectionRequest and a Challenge carry. Readers take both; IssueToken writes layout 2.
enum class TokenLayout : std::uint8_t {
  kV1 = 1,  // FCTOKEN1: the 96-byte private token names its session by id only.
  kV2 = 2,  // FCTOKEN2: the 160-byte private token also carries the session's name.
};

// A session name, held without allocating (the server copies it with every handshake it hands
// between threads). At most 63 bytes; IssueToken only writes UTF-8 without control characters, but
// a reader takes the bytes as sealed (whoever holds the shared key wrote them), so code that prints
// a name escapes it (EscapeSessionName).
inline constexpr std::size_t kMaxSessionNameBytes = 63;
struct SessionName {
  std::uint8_t size = 0;
  std::array<std::uint8_t, kMaxSessionNameBytes> bytes{};  // Zero after `size`.
  // FACECAST_CHECKs that `name` fits.
  static SessionName From(std::string_view name);
  std::string_view view() const { return {reinterpret_cast<const char*>(bytes.data()), size}; }
  bool empty() const { return size == 0; }
};
// Why `name` cannot name a session ("" when it can): 1..63 bytes of UTF-8 without control
// characters (C0, DEL, C1). Messages start with the field, "--session: ...".
std::string SessionNameError(std::string_view name);
// `name` for a log line: printable ASCII and valid UTF-8 as they are; a backslash, a quote, control
// characters and invalid bytes as \xHH. Writes a NUL-terminated text into `out` (give it
// kEscapedSessionNameBytes: 4 per byte) and returns it. Allocates nothing.
inline constexpr std::size_t kEscapedSessionNameBytes = 4 * kMaxSessionNameBytes + 1;
const char* EscapeSessionName(std::string_view name, std::span<char, kEscapedSessionNameBytes> out);

// The sealed part of a token: only the issuer and the servers can read it.
struct PrivateToken {
  std::uint64_t session_id = 0;
  std::uint32_t participant_id = 0;
  Role role = Role::kPublish;
  std::uint32_t timeout_s = 5;  // Connection timeout the server applies to this client.
  Key client_to_server_key{};
  Key server_to_client_key{};
  SessionName session_name;  // Layout 2 only (empty in layout 1); hashes to session_id.
  TokenLayout layout = TokenLayout::kV2;
};
inline constexpr std::size_t kPrivateTokenBytesV1 = 96;
inline constexpr std::size_t kPrivateTokenBytes = 160;  // Layout 2: + name length (1) + name (63).
inline constexpr std::size_t kSealedPrivateTokenBytesV1 = kPrivateTokenBytesV1 + kAeadTagBytes;
inline constexpr std::size_t kSealedPrivateTokenBytes = kPrivateTokenBytes + kAeadTagBytes;  // 176
std::size_t PrivateTokenBytes(TokenLayout layout);        // 96 or 160
std::size_t SealedPrivateTokenBytes(TokenLayout layout);  // 112 or 176

// The sealed private token as it travels: its layout says how many of `bytes` it uses.
struct SealedPrivateToken {
  TokenLayout layout = TokenLayout::kV2;
  std::array<std::uint8_t, kSealedPrivateTokenBytes> bytes{};
  std::span<const std::uint8_t> span() const { return {bytes.data(), size()}; }
  std::span<std::uint8_t> span() { return {bytes.data(), size()}; }
  std::size_t size() const { return SealedPrivateTokenBytes(layout); }
};

// Associated data of the sealed private token: version info | protocol id | expire time (LE).
// Seals `token` in its own layout (token.layout); layout 2 needs a session name.
SealedPrivateToken SealPrivateToken(const PrivateToken& token, std::uint64_t expire_unix_s,
                                    const TokenNonce& nonce, const Key& shared_key);
// kTokenInvalid when the bytes were not sealed with `shared_key` for this expiry and nonce
// (forged, altered, or another version), or when the opened fields are invalid (role, participant
// id 0, timeout outside 1..3600; in layout 2 a name of 0 or over 63 bytes, or one that does not
// hash to the session id). Sets out->layout from `sealed`.
DropReason OpenPrivateToken(const SealedPrivateToken& sealed, std::uint64_t expire_unix_s,
                            const TokenNonce& nonce, const Key& shared_key, PrivateToken* out);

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
// The token file's size: layout 2 (FCTOKEN2, what IssueToken writes) and layout 1 (FCTOKEN1).
inline constexpr std::size_t kConnectTokenBytes = 448;
inline constexpr std::size_t kConnectTokenBytesV1 = 384;
std::size_t ConnectTokenBytes(TokenLayout layout);

struct TokenRequest {
  std::string server_address;  // HOST:PORT
  std::string session_name;
  std::uint32_t participant_id = 0;
  Role role = Role::kPublish;
  std::uint64_t ttl_s = 3600;
  std::uint32_t timeout_s = 5;
  // Layout 1 only to test that older tokens still work; layout 1 cannot carry the name.
  TokenLayout layout = TokenLayout::kV2;
  bool IsValid(std::string* why) const;
};

// Issues a token that expires `ttl_s` after `now_unix_s`, with fresh random keys and nonce.
Result<ConnectToken> IssueToken(const TokenRequest& request, const Key& shared_key,
                                std::uint64_t now_unix_s);

// The token file (PROTOCOL.md, "Connect token"): ConnectTokenBytes(token.sealed.layout) bytes,
// FCTOKEN2 or FCTOKEN1. ParseToken takes either.
std::vector<std::uint8_t> SerializeToken(const ConnectToken& token);
Result<ConnectToken> ParseToken(std::span<const std::uint8_t> bytes);
Status WriteTokenFile(const std::filesystem::path& path, const ConnectToken& token);
Result<ConnectToken> ReadTokenFile(const std::filesystem::path& path);

std::uint64_t UnixNowSeconds();

}  // namespace facecast::protocol
