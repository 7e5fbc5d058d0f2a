#include "facecast/protocol/token.h"

#include <sodium.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>

#include "facecast/protocol/wire.h"
#include "facecast/shared/byte_stream.h"
#include "facecast/shared/endpoint.h"
#include "facecast/shared/files.h"
#include "session_name_layout.h"

namespace facecast::protocol {
namespace {

bool g_crypto_ready = false;

void CheckReady() { FACECAST_CHECK(g_crypto_ready); }

constexpr std::array<std::uint8_t, 8> kTokenMagicV1 = {'F', 'C', 'T', 'O', 'K', 'E', 'N', '1'};
constexpr std::array<std::uint8_t, 8> kTokenMagicV2 = {'F', 'C', 'T', 'O', 'K', 'E', 'N', '2'};
constexpr std::size_t kMaxAddressBytes = 63;
static_assert(kMaxSessionNameBytes == kMaxAddressBytes);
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
  for (std::size_t i = 0; i < 8; ++i) std::snprintf(hex + 2 * i, 3, "%02x", hash[i]);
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

// The code point of the UTF-8 sequence at text[at] and its length, or 0 when it is not valid UTF-8
// (truncated, overlong, a surrogate or above U+10FFFF).
int DecodeUtf8(std::string_view text, std::size_t at, std::uint32_t* code_point) {
  const auto byte = [&](std::size_t i) { return static_cast<std::uint8_t>(text[i]); };
  const std::uint8_t b0 = byte(at);
  int n = 0;
  std::uint32_t cp = 0;
  std::uint32_t min = 0;
  if (b0 < 0x80) {
    *code_point = b0;
    return 1;
  } else if ((b0 & 0xe0) == 0xc0) {
    n = 2, cp = b0 & 0x1fu, min = 0x80;
  } else if ((b0 & 0xf0) == 0xe0) {
    n = 3, cp = b0 & 0x0fu, min = 0x800;
  } else if ((b0 & 0xf8) == 0xf0) {
    n = 4, cp = b0 & 0x07u, min = 0x10000;
  } else {
    return 0;
  }
  if (text.size() - at < static_cast<std::size_t>(n)) return 0;
  for (int i = 1; i < n; ++i) {
    const std::uint8_t b = byte(at + static_cast<std::size_t>(i));
    if ((b & 0xc0) != 0x80) return 0;
    cp = (cp << 6) | (b & 0x3fu);
  }
  if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return 0;
  *code_point = cp;
  return n;
}

// Characters a name may not hold: they would break or disguise a log line (C0 and C1 controls,
// DEL, line and paragraph separators, bidirectional overrides and isolates).
bool IsHostileCodePoint(std::uint32_t cp) {
  return cp < 0x20 || cp == 0x7f || (cp >= 0x80 && cp < 0xa0) || cp == 0x2028 || cp == 0x2029 ||
         (cp >= 0x202a && cp <= 0x202e) || (cp >= 0x2066 && cp <= 0x2069);
}

}  // namespace

SessionName SessionName::From(std::string_view name) {
  FACECAST_CHECK(name.size() <= kMaxSessionNameBytes);
  SessionName n;
  n.size = static_cast<std::uint8_t>(name.size());
  if (!name.empty()) std::memcpy(n.bytes.data(), name.data(), name.size());
  return n;
}

std::string SessionNameError(std::string_view name) {
  if (name.empty() || name.size() > kMaxSessionNameBytes) {
    return "--session: expected a name of 1 to 63 bytes, got " + std::to_string(name.size());
  }
  for (std::size_t at = 0; at < name.size();) {
    std::uint32_t cp = 0;
    const int n = DecodeUtf8(name, at, &cp);
    if (n == 0) {
      return "--session: byte " + std::to_string(at + 1) +
             " of the name is not valid UTF-8 (expected a UTF-8 name)";
    }
    if (IsHostileCodePoint(cp)) {
      char hex[16];
      std::snprintf(hex, sizeof hex, "U+%04X", static_cast<unsigned>(cp));
      return "--session: byte " + std::to_string(at + 1) +
             " of the name is the control character " + hex + " (expected printable characters)";
    }
    at += static_cast<std::size_t>(n);
  }
  return "";
}

const char* EscapeSessionName(std::string_view name,
                              std::span<char, kEscapedSessionNameBytes> out) {
  std::size_t w = 0;
  const std::size_t n = std::min(name.size(), kMaxSessionNameBytes);
  for (std::size_t at = 0; at < n;) {
    std::uint32_t cp = 0;
    const int len = DecodeUtf8(name.substr(0, n), at, &cp);
    if (len > 0 && !IsHostileCodePoint(cp) && cp != '\\' && cp != '\'' && cp != '"') {
      std::memcpy(out.data() + w, name.data() + at, static_cast<std::size_t>(len));
      w += static_cast<std::size_t>(len);
      at += static_cast<std::size_t>(len);
      continue;
    }
    // One byte at a time, so a sequence that is valid but hostile shows all its bytes.
    const int escaped = len > 0 ? len : 1;
    for (int i = 0; i < escaped; ++i) {
      std::snprintf(
          out.data() + w, 5, "\\x%02x",
          static_cast<unsigned>(static_cast<std::uint8_t>(name[at + static_cast<std::size_t>(i)])));
      w += 4;
    }
    at += static_cast<std::size_t>(escaped);
  }
  out[w] = '\0';
  return out.data();
}

namespace {

// The private token's plaintext (96 bytes in layout 1, 160 in layout 2; PROTOCOL.md, "Connect
// token"). Layout 2 is layout 1 and then the session name.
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
  if (t.layout == TokenLayout::kV1) return;
  SerializeSessionName(s, t.session_name);
  // The issuer wrote both; a name that is not the session's would put another name in the logs.
  s.Check(SessionIdFromName(t.session_name.view()) == t.session_id,
          "session name (does not hash to the session id)");
}

}  // namespace

std::size_t PrivateTokenBytes(TokenLayout layout) {
  return layout == TokenLayout::kV1 ? kPrivateTokenBytesV1 : kPrivateTokenBytes;
}
std::size_t SealedPrivateTokenBytes(TokenLayout layout) {
  return PrivateTokenBytes(layout) + kAeadTagBytes;
}
std::size_t ConnectTokenBytes(TokenLayout layout) {
  return layout == TokenLayout::kV1 ? kConnectTokenBytesV1 : kConnectTokenBytes;
}

SealedPrivateToken SealPrivateToken(const PrivateToken& token, std::uint64_t expire_unix_s,
                                    const TokenNonce& nonce, const Key& shared_key) {
  CheckReady();
  FACECAST_CHECK(token.layout == TokenLayout::kV1 || !token.session_name.empty());
  std::array<std::uint8_t, kPrivateTokenBytes> buffer{};
  const auto plain = std::span(buffer).first(PrivateTokenBytes(token.layout));
  ByteWriter w(plain);
  Serialize(w, token);
  FACECAST_CHECK(w.ok() && w.size() == plain.size());
  const auto ad = TokenAd(expire_unix_s);
  SealedPrivateToken sealed;
  sealed.layout = token.layout;
  unsigned long long sealed_len = 0;
  crypto_aead_xchacha20poly1305_ietf_encrypt(sealed.bytes.data(), &sealed_len, plain.data(),
                                             plain.size(), ad.data(), ad.size(), nullptr,
                                             nonce.data(), shared_key.data());
  FACECAST_CHECK(sealed_len == sealed.size());
  sodium_memzero(buffer.data(), buffer.size());
  return sealed;
}

DropReason OpenPrivateToken(const SealedPrivateToken& sealed, std::uint64_t expire_unix_s,
                            const TokenNonce& nonce, const Key& shared_key, PrivateToken* out) {
  CheckReady();
  std::array<std::uint8_t, kPrivateTokenBytes> buffer{};
  const auto plain = std::span(buffer).first(PrivateTokenBytes(sealed.layout));
  unsigned long long plain_len = 0;
  const auto ad = TokenAd(expire_unix_s);
  if (crypto_aead_xchacha20poly1305_ietf_decrypt(plain.data(), &plain_len, nullptr,
                                                 sealed.bytes.data(), sealed.size(), ad.data(),
                                                 ad.size(), nonce.data(), shared_key.data()) != 0) {
    return DropReason::kTokenInvalid;
  }
  out->layout = sealed.layout;
  out->session_name = {};
  ByteReader r(plain);
  Serialize(r, *out);
  sodium_memzero(buffer.data(), buffer.size());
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
  if (std::string e = SessionNameError(session_name); !e.empty()) return fail(e);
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
  priv.layout = request.layout;
  if (request.layout == TokenLayout::kV2)
    priv.session_name = SessionName::From(request.session_name);
  token.sealed = SealPrivateToken(priv, token.expire_unix_s, token.nonce, shared_key);
  return token;
}

namespace {

// The token file (448 bytes in layout 2, 384 in layout 1; PROTOCOL.md, "Connect token"). The
// layouts differ only in the magic and the sealed private token's size.
template <typename Stream>
void Serialize(Stream& s, StreamRef<Stream, ConnectToken> t) {
  if (t.sealed.layout == TokenLayout::kV1) {
    s.Constant(kTokenMagicV1, "magic FCTOKEN1");
  } else {
    s.Constant(kTokenMagicV2, "magic FCTOKEN2");
  }
  s.Constant(kVersionInfo, "version info FCAST001");
  s.Constant(LittleEndianBytes(kProtocolId), "protocol id");
  s.Uint(t.create_unix_s, "create time");
  s.Uint(t.expire_unix_s, "expire time");
  s.Check(t.expire_unix_s >= t.create_unix_s, "expire time before create time");
  s.Bytes(t.nonce, "token nonce");
  s.Bytes(t.sealed.span(), "sealed private token");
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

std::vector<std::uint8_t> SerializeToken(const ConnectToken& token) {
  std::vector<std::uint8_t> b(ConnectTokenBytes(token.sealed.layout));
  ByteWriter w(b);
  Serialize(w, token);
  FACECAST_CHECK(w.ok() && w.size() == b.size());
  return b;
}

Result<ConnectToken> ParseToken(std::span<const std::uint8_t> b) {
  ConnectToken t;
  if (b.size() == kConnectTokenBytes) {
    t.sealed.layout = TokenLayout::kV2;
  } else if (b.size() == kConnectTokenBytesV1) {
    t.sealed.layout = TokenLayout::kV1;
  } else {
    return Status::Error("connect token: expected " + std::to_string(kConnectTokenBytes) +
                         " bytes (FCTOKEN2; " + std::to_string(kConnectTokenBytesV1) +
                         " for an older FCTOKEN1 token), got " + std::to_string(b.size()));
  }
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
