#include "facecast/protocol/token.h"

#include <sodium.h>
#include <sys/stat.h>

#include <chrono>
#include <cstdio>
#include <cstring>

#include "facecast/protocol/wire.h"
#include "facecast/shared/byte_stream.h"
#include "facecast/shared/endpoint.h"
#include "facecast/shared/files.h"

namespace facecast::protocol {
namespace {

bool g_crypto_ready = false;

void CheckReady() { FACECAST_CHECK(g_crypto_ready); }

constexpr std::array<std::uint8_t, 8> kTokenMagic = {'F', 'C', 'T', 'O', 'K', 'E', 'N', '1'};
constexpr std::size_t kMaxAddressBytes = 63;
constexpr std::uint32_t kMaxTimeoutS = 3600;

std::array<std::uint8_t, 24> TokenAd(std::uint64_t expire_unix_s) {
  std::array<std::uint8_t, 24> ad{};
  std::memcpy(ad.data(), kVersionInfo.data(), 8);
  PutU64(ad.data() + 8, kProtocolId);
  PutU64(ad.data() + 16, expire_unix_s);
  return ad;
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

bool InitCrypto() {
  if (sodium_init() < 0) return false;
  g_crypto_ready = true;
  return true;
}

void RandomBytes(std::span<std::uint8_t> out) {
  CheckReady();
  randombytes_buf(out.data(), out.size());
}

Key RandomKey() {
  Key key;
  RandomBytes(key);
  return key;
}

std::string KeyFingerprint(const Key& key) {
  unsigned char hash[crypto_generichash_BYTES_MIN];
  crypto_generichash(hash, sizeof hash, key.data(), key.size(), nullptr, 0);
  char hex[2 * 8 + 1];
  for (int i = 0; i < 8; ++i) std::snprintf(hex + 2 * i, 3, "%02x", hash[i]);
  return hex;
}

std::string_view ToString(Role role) { return role == Role::kSubscribe ? "subscribe" : "publish"; }

bool ParseRole(std::string_view word, Role* role) {
  if (word == "publish") {
    *role = Role::kPublish;
  } else if (word == "subscribe") {
    *role = Role::kSubscribe;
  } else {
    return false;
  }
  return true;
}

Status WriteKeyFile(const std::filesystem::path& path, const Key& key) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string text;
  for (std::uint8_t b : key) {
    text += kHex[b >> 4];
    text += kHex[b & 15];
  }
  text += '\n';
  return WriteFileAtomically(path, text, 0600);
}

Result<Key> ReadKeyFile(const std::filesystem::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    return Status::Error(path.string() +
                         ": cannot read the key file (create one with --generate-key)");
  }
  if ((st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%03o", static_cast<unsigned>(st.st_mode & 0777));
    return Status::Error(path.string() + ": key file mode is " + mode +
                         ", readable by group or others; expected owner-only (chmod 600)");
  }
  Result<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  std::string_view s = *text;
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' '))
    s.remove_suffix(1);
  if (s.size() != 2 * kKeyBytes) {
    return Status::Error(path.string() + ":1: expected 64 hex characters (a 32-byte key), got " +
                         std::to_string(s.size()) + " characters");
  }
  Key key{};
  for (std::size_t i = 0; i < kKeyBytes; ++i) {
    const int hi = HexValue(s[2 * i]);
    const int lo = HexValue(s[2 * i + 1]);
    if (hi < 0 || lo < 0) {
      return Status::Error(path.string() + ":1:" + std::to_string(2 * i + 1) +
                           ": expected a hex digit");
    }
    key[i] = static_cast<std::uint8_t>(hi * 16 + lo);
  }
  return key;
}

std::uint64_t SessionIdFromName(std::string_view name) {
  CheckReady();
  std::uint8_t hash[32];
  crypto_generichash(hash, sizeof hash, reinterpret_cast<const unsigned char*>(name.data()),
                     name.size(), nullptr, 0);
  return GetU64(hash);
}

namespace {

// The private token's plaintext (96 bytes; PROTOCOL.md, "Connect token").
template <typename Stream>
void Serialize(Stream& s, StreamRef<Stream, PrivateToken> t) {
  s.Uint(t.session_id, "session id");
  s.Uint(t.participant_id, "participant id");
  s.Check(t.participant_id != 0, "participant id");
  s.Enum(t.role, 1, kRoleCount, "role");
  s.Zeros(3, "padding");
  s.Uint(t.timeout_s, "timeout");
  s.Check(t.timeout_s >= 1 && t.timeout_s <= kMaxTimeoutS, "timeout");
  s.Bytes(t.client_to_server_key, "client-to-server token key");
  s.Bytes(t.server_to_client_key, "server-to-client token key");
  s.Zeros(12, "padding");
}

}  // namespace

SealedPrivateToken SealPrivateToken(const PrivateToken& token, std::uint64_t expire_unix_s,
                                    const TokenNonce& nonce, const Key& shared_key) {
  CheckReady();
  std::array<std::uint8_t, kPrivateTokenBytes> plain{};
  ByteWriter w(plain);
  Serialize(w, token);
  FACECAST_CHECK(w.ok() && w.size() == kPrivateTokenBytes);
  const auto ad = TokenAd(expire_unix_s);
  SealedPrivateToken sealed{};
  unsigned long long sealed_len = 0;
  crypto_aead_xchacha20poly1305_ietf_encrypt(sealed.data(), &sealed_len, plain.data(), plain.size(),
                                             ad.data(), ad.size(), nullptr, nonce.data(),
                                             shared_key.data());
  FACECAST_CHECK(sealed_len == sealed.size());
  sodium_memzero(plain.data(), plain.size());
  return sealed;
}

DropReason OpenPrivateToken(std::span<const std::uint8_t, kSealedPrivateTokenBytes> sealed,
                            std::uint64_t expire_unix_s, const TokenNonce& nonce,
                            const Key& shared_key, PrivateToken* out) {
  CheckReady();
  std::array<std::uint8_t, kPrivateTokenBytes> plain{};
  unsigned long long plain_len = 0;
  const auto ad = TokenAd(expire_unix_s);
  if (crypto_aead_xchacha20poly1305_ietf_decrypt(plain.data(), &plain_len, nullptr, sealed.data(),
                                                 sealed.size(), ad.data(), ad.size(), nonce.data(),
                                                 shared_key.data()) != 0) {
    return DropReason::kTokenInvalid;
  }
  ByteReader r(plain);
  Serialize(r, *out);
  sodium_memzero(plain.data(), plain.size());
  return r.ok() ? DropReason::kNone : DropReason::kTokenInvalid;
}

bool TokenRequest::IsValid(std::string* why) const {
  auto fail = [&](std::string message) {
    *why = std::move(message);
    return false;
  };
  if (server_address.empty() || server_address.size() > kMaxAddressBytes)
    return fail("--server: expected HOST:PORT of at most 63 bytes");
  // Checked here, where the token is made, so that a client does not find out at connect time.
  if (Result<Endpoint> e = ParseHostPort(server_address); !e.ok())
    return fail("--server: " + e.message() + " (host names other than localhost are not resolved)");
  if (session_name.empty() || session_name.size() > kMaxAddressBytes) {
    return fail("--session: expected a name of 1 to 63 bytes");
  }
  if (participant_id == 0) return fail("--participant: expected an id from 1 to 4294967295");
  if (ttl_s < 1 || ttl_s > 366ull * 24 * 3600) return fail("--ttl: expected 1 s to 366 days");
  if (timeout_s < 1 || timeout_s > 3600) return fail("--timeout: expected 1 to 3600 s");
  return true;
}

Result<ConnectToken> IssueToken(const TokenRequest& request, const Key& shared_key,
                                std::uint64_t now_unix_s) {
  std::string why;
  if (!request.IsValid(&why)) return Status::Error(why);
  ConnectToken token;
  token.create_unix_s = now_unix_s;
  token.expire_unix_s = now_unix_s + request.ttl_s;
  RandomBytes(token.nonce);
  token.client_to_server_key = RandomKey();
  token.server_to_client_key = RandomKey();
  token.timeout_s = request.timeout_s;
  token.participant_id = request.participant_id;
  token.role = request.role;
  token.server_address = request.server_address;
  token.session_name = request.session_name;
  PrivateToken priv;
  priv.session_id = SessionIdFromName(request.session_name);
  priv.participant_id = request.participant_id;
  priv.role = request.role;
  priv.timeout_s = request.timeout_s;
  priv.client_to_server_key = token.client_to_server_key;
  priv.server_to_client_key = token.server_to_client_key;
  token.sealed = SealPrivateToken(priv, token.expire_unix_s, token.nonce, shared_key);
  return token;
}

namespace {

// The token file (384 bytes; PROTOCOL.md, "Connect token").
template <typename Stream>
void Serialize(Stream& s, StreamRef<Stream, ConnectToken> t) {
  s.Constant(kTokenMagic, "magic FCTOKEN1");
  s.Constant(kVersionInfo, "version info FCAST001");
  s.Constant(LittleEndianBytes(kProtocolId), "protocol id");
  s.Uint(t.create_unix_s, "create time");
  s.Uint(t.expire_unix_s, "expire time");
  s.Check(t.expire_unix_s >= t.create_unix_s, "expire time before create time");
  s.Bytes(t.nonce, "token nonce");
  s.Bytes(t.sealed, "sealed private token");
  s.Uint(t.timeout_s, "timeout");
  s.Check(t.timeout_s >= 1 && t.timeout_s <= kMaxTimeoutS, "timeout 1..3600 s");
  s.Bytes(t.client_to_server_key, "client-to-server token key");
  s.Bytes(t.server_to_client_key, "server-to-client token key");
  s.Uint(t.participant_id, "participant id");
  s.Check(t.participant_id != 0, "participant id not 0");
  s.Enum(t.role, 1, kRoleCount, "role 1 or 2");
  s.String(t.server_address, kMaxAddressBytes + 1, kMaxAddressBytes, "server address length 1..63");
  s.String(t.session_name, kMaxAddressBytes + 1, kMaxAddressBytes, "session name length 1..63");
  s.Zeros(5, "padding");
}

}  // namespace

std::array<std::uint8_t, kConnectTokenBytes> SerializeToken(const ConnectToken& token) {
  std::array<std::uint8_t, kConnectTokenBytes> b{};
  ByteWriter w(b);
  Serialize(w, token);
  FACECAST_CHECK(w.ok() && w.size() == kConnectTokenBytes);
  return b;
}

Result<ConnectToken> ParseToken(std::span<const std::uint8_t> b) {
  if (b.size() != kConnectTokenBytes) {
    return Status::Error("connect token: expected " + std::to_string(kConnectTokenBytes) +
                         " bytes, got " + std::to_string(b.size()));
  }
  ConnectToken t;
  ByteReader r(b);
  Serialize(r, t);
  if (!r.ok()) return Status::Error("connect token: " + r.ErrorMessage());
  return t;
}

Status WriteTokenFile(const std::filesystem::path& path, const ConnectToken& token) {
  const auto bytes = SerializeToken(token);
  return WriteFileAtomically(
      path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), 0600);
}

Result<ConnectToken> ReadTokenFile(const std::filesystem::path& path) {
  Result<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  Result<ConnectToken> token = ParseToken(std::span<const std::uint8_t>(
      reinterpret_cast<const std::uint8_t*>(bytes->data()), bytes->size()));
  if (!token.ok()) return Status::Error(path.string() + ": " + token.message());
  return token;
}

std::uint64_t UnixNowSeconds() {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::seconds>(
                                        std::chrono::system_clock::now().time_since_epoch())
                                        .count());
}

}  // namespace facecast::protocol
