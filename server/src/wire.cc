#include "facecast/server/wire.h"

#include <sodium.h>

#include <cstring>

namespace facecast::net {
namespace {

constexpr std::uint8_t kC2sLabel[12] = {'f', 'a', 'c', 'e', 'c', 'a', 's', 't', '-', 'c', '2', 's'};
constexpr std::uint8_t kS2cLabel[12] = {'f', 'a', 'c', 'e', 'c', 'a', 's', 't', '-', 's', '2', 'c'};

bool AllowedDirection(PacketType type, bool client_to_server) {
  switch (type) {
    case PacketType::kConnectionRequest:
    case PacketType::kChallengeResponse:
      return client_to_server;
    case PacketType::kChallenge:
    case PacketType::kDenied:
    case PacketType::kWelcome:
    case PacketType::kControl:
      return !client_to_server;
    case PacketType::kFrame:
    case PacketType::kKeepalive:
    case PacketType::kDisconnect:
      return true;
  }
  return false;
}

bool IsHandshake(PacketType type) {
  return type == PacketType::kConnectionRequest || type == PacketType::kChallenge ||
         type == PacketType::kChallengeResponse || type == PacketType::kDenied;
}

void MakeNonce(std::uint64_t sequence, std::uint8_t nonce[12]) {
  PutU64(nonce, sequence);
  nonce[8] = nonce[9] = nonce[10] = nonce[11] = 0;
}

// AD = protocol id (8) | header bytes (<= 11).
std::size_t MakeAd(std::span<const std::uint8_t> header, std::uint8_t ad[8 + kMaxEncryptedHeaderBytes]) {
  PutU64(ad, kProtocolId);
  std::memcpy(ad + 8, header.data(), header.size());
  return 8 + header.size();
}

std::array<std::uint8_t, 8 + 18> ChallengeAd(const AddressBytes& client) {
  std::array<std::uint8_t, 26> ad{};
  PutU64(ad.data(), kProtocolId);
  std::memcpy(ad.data() + 8, client.data(), client.size());
  return ad;
}

}  // namespace

const char* ToString(DropReason reason) {
  switch (reason) {
    case DropReason::kNone: return "none";
    case DropReason::kTooSmall: return "too_small";
    case DropReason::kTooLarge: return "too_large";
    case DropReason::kBadPrefix: return "bad_prefix";
    case DropReason::kBadSize: return "bad_size";
    case DropReason::kBadVersion: return "bad_version";
    case DropReason::kTokenExpired: return "token_expired";
    case DropReason::kTokenInvalid: return "token_invalid";
    case DropReason::kChallengeInvalid: return "challenge_invalid";
    case DropReason::kUnknownConnection: return "unknown_connection";
    case DropReason::kDecryptFailed: return "decrypt_failed";
    case DropReason::kReplayed: return "replayed";
    case DropReason::kRateLimited: return "rate_limited";
    case DropReason::kMalformed: return "malformed";
    case DropReason::kServerFull: return "server_full";
    case DropReason::kSendFailed: return "send_failed";
    case DropReason::kForbidden: return "forbidden";
  }
  return "unknown";
}

int SequenceBytes(std::uint64_t sequence) {
  int n = 1;
  while (n < 8 && (sequence >> (8 * n)) != 0) ++n;
  return n;
}

DropReason ReadHeader(std::span<const std::uint8_t> d, bool client_to_server, Header* out) {
  if (d.empty()) return DropReason::kTooSmall;
  if (d.size() > kMaxDatagramBytes) return DropReason::kTooLarge;
  const std::uint8_t prefix = d[0];
  const int type = prefix & 0x0f;
  const int seq_bytes = prefix >> 4;
  if (type >= kPacketTypeCount) return DropReason::kBadPrefix;
  out->type = static_cast<PacketType>(type);
  if (!AllowedDirection(out->type, client_to_server)) return DropReason::kBadPrefix;
  if (IsHandshake(out->type)) {
    if (seq_bytes != 0) return DropReason::kBadPrefix;
    out->sequence_bytes = 0;
    out->header_bytes = 1;
    return DropReason::kNone;
  }
  if (seq_bytes < 1 || seq_bytes > 8) return DropReason::kBadPrefix;
  std::size_t at = 1;
  if (client_to_server) {
    if (d.size() < at + 2) return DropReason::kTooSmall;
    out->connection_id = GetU16(&d[at]);
    at += 2;
  } else {
    out->connection_id = 0;
  }
  if (d.size() < at + seq_bytes + kAeadTagBytes) return DropReason::kTooSmall;
  std::uint64_t seq = 0;
  for (int i = 0; i < seq_bytes; ++i) seq |= static_cast<std::uint64_t>(d[at + i]) << (8 * i);
  at += seq_bytes;
  out->sequence_bytes = seq_bytes;
  out->sequence = seq;
  out->header_bytes = at;
  return DropReason::kNone;
}

std::size_t WriteEncrypted(PacketType type, bool client_to_server, std::uint16_t connection_id,
                           std::uint64_t sequence, std::span<const std::uint8_t> plaintext,
                           const Key& key, std::span<std::uint8_t> out) {
  const int seq_bytes = SequenceBytes(sequence);
  std::size_t at = 0;
  out[at++] = static_cast<std::uint8_t>(static_cast<int>(type) | (seq_bytes << 4));
  if (client_to_server) {
    PutU16(&out[at], connection_id);
    at += 2;
  }
  for (int i = 0; i < seq_bytes; ++i) out[at++] = static_cast<std::uint8_t>(sequence >> (8 * i));
  FACECAST_CHECK(at + plaintext.size() + kAeadTagBytes <= out.size());
  std::uint8_t ad[8 + kMaxEncryptedHeaderBytes];
  const std::size_t ad_len = MakeAd(out.first(at), ad);
  std::uint8_t nonce[12];
  MakeNonce(sequence, nonce);
  unsigned long long cipher_len = 0;
  crypto_aead_chacha20poly1305_ietf_encrypt(&out[at], &cipher_len, plaintext.data(), plaintext.size(),
                                            ad, ad_len, nullptr, nonce, key.data());
  return at + static_cast<std::size_t>(cipher_len);
}

int OpenEncrypted(std::span<const std::uint8_t> d, const Header& header, const Key& key,
                  std::span<std::uint8_t> plaintext) {
  if (d.size() < header.header_bytes + kAeadTagBytes) return -1;
  std::uint8_t ad[8 + kMaxEncryptedHeaderBytes];
  const std::size_t ad_len = MakeAd(d.first(header.header_bytes), ad);
  std::uint8_t nonce[12];
  MakeNonce(header.sequence, nonce);
  const std::size_t cipher_len = d.size() - header.header_bytes;
  if (plaintext.size() < cipher_len - kAeadTagBytes) return -1;
  unsigned long long plain_len = 0;
  if (crypto_aead_chacha20poly1305_ietf_decrypt(plaintext.data(), &plain_len, nullptr,
                                                &d[header.header_bytes], cipher_len, ad, ad_len,
                                                nonce, key.data()) != 0) {
    return -1;
  }
  return static_cast<int>(plain_len);
}

std::size_t WriteConnectionRequest(const ConnectionRequest& r, std::span<std::uint8_t> out) {
  FACECAST_CHECK(out.size() >= kConnectionRequestBytes);
  std::memset(out.data(), 0, kConnectionRequestBytes);
  out[0] = static_cast<std::uint8_t>(PacketType::kConnectionRequest);
  std::memcpy(&out[1], kVersionInfo.data(), 8);
  PutU64(&out[9], kProtocolId);
  PutU64(&out[17], r.expire_unix_s);
  std::memcpy(&out[25], r.token_nonce.data(), kTokenNonceBytes);
  std::memcpy(&out[49], r.sealed_token.data(), kSealedPrivateTokenBytes);
  std::memcpy(&out[161], r.client_salt.data(), kSaltBytes);
  return kConnectionRequestBytes;
}

DropReason ReadConnectionRequest(std::span<const std::uint8_t> d, ConnectionRequest* out) {
  if (d.size() != kConnectionRequestBytes) return DropReason::kBadSize;
  if (d[0] != static_cast<std::uint8_t>(PacketType::kConnectionRequest)) return DropReason::kBadPrefix;
  if (std::memcmp(&d[1], kVersionInfo.data(), 8) != 0 || GetU64(&d[9]) != kProtocolId) {
    return DropReason::kBadVersion;
  }
  out->expire_unix_s = GetU64(&d[17]);
  std::memcpy(out->token_nonce.data(), &d[25], kTokenNonceBytes);
  std::memcpy(out->sealed_token.data(), &d[49], kSealedPrivateTokenBytes);
  std::memcpy(out->client_salt.data(), &d[161], kSaltBytes);
  return DropReason::kNone;
}

std::size_t WriteChallenge(const ChallengeToken& c, const ChallengeNonce& nonce,
                           const Key& challenge_key, const AddressBytes& client,
                           std::span<std::uint8_t> out) {
  FACECAST_CHECK(out.size() >= kChallengeBytes);
  std::array<std::uint8_t, kChallengePlainBytes> plain{};
  PutU64(&plain[0], c.token.session_id);
  PutU32(&plain[8], c.token.participant_id);
  plain[12] = static_cast<std::uint8_t>(c.token.role);
  PutU32(&plain[16], c.token.timeout_s);
  PutU64(&plain[20], c.token_expire_unix_s);
  PutU64(&plain[28], c.issued_us);
  std::memcpy(&plain[36], c.token.client_to_server_key.data(), kKeyBytes);
  std::memcpy(&plain[68], c.token.server_to_client_key.data(), kKeyBytes);
  std::memcpy(&plain[100], c.client_salt.data(), kSaltBytes);
  out[0] = static_cast<std::uint8_t>(PacketType::kChallenge);
  std::memcpy(&out[1], nonce.data(), kTokenNonceBytes);
  const auto ad = ChallengeAd(client);
  unsigned long long len = 0;
  crypto_aead_xchacha20poly1305_ietf_encrypt(&out[25], &len, plain.data(), plain.size(), ad.data(),
                                             ad.size(), nullptr, nonce.data(), challenge_key.data());
  sodium_memzero(plain.data(), plain.size());
  FACECAST_CHECK(len == kSealedChallengeBytes);
  return kChallengeBytes;
}

DropReason ReadChallengeBytes(std::span<const std::uint8_t> d, PacketType expected,
                              ChallengeNonce* nonce,
                              std::array<std::uint8_t, kSealedChallengeBytes>* sealed) {
  if (d.size() != kChallengeBytes) return DropReason::kBadSize;
  if (d[0] != static_cast<std::uint8_t>(expected)) return DropReason::kBadPrefix;
  std::memcpy(nonce->data(), &d[1], kTokenNonceBytes);
  std::memcpy(sealed->data(), &d[25], kSealedChallengeBytes);
  return DropReason::kNone;
}

std::size_t WriteChallengeResponse(const ChallengeNonce& nonce,
                                   std::span<const std::uint8_t, kSealedChallengeBytes> sealed,
                                   std::span<std::uint8_t> out) {
  FACECAST_CHECK(out.size() >= kChallengeResponseBytes);
  out[0] = static_cast<std::uint8_t>(PacketType::kChallengeResponse);
  std::memcpy(&out[1], nonce.data(), kTokenNonceBytes);
  std::memcpy(&out[25], sealed.data(), kSealedChallengeBytes);
  return kChallengeResponseBytes;
}

bool OpenChallenge(const ChallengeNonce& nonce,
                   std::span<const std::uint8_t, kSealedChallengeBytes> sealed,
                   const Key& challenge_key, const AddressBytes& client, ChallengeToken* out) {
  std::array<std::uint8_t, kChallengePlainBytes> plain{};
  const auto ad = ChallengeAd(client);
  unsigned long long len = 0;
  if (crypto_aead_xchacha20poly1305_ietf_decrypt(plain.data(), &len, nullptr, sealed.data(),
                                                 sealed.size(), ad.data(), ad.size(), nonce.data(),
                                                 challenge_key.data()) != 0) {
    return false;
  }
  out->token.session_id = GetU64(&plain[0]);
  out->token.participant_id = GetU32(&plain[8]);
  out->token.role = static_cast<Role>(plain[12]);
  out->token.timeout_s = GetU32(&plain[16]);
  out->token_expire_unix_s = GetU64(&plain[20]);
  out->issued_us = GetU64(&plain[28]);
  std::memcpy(out->token.client_to_server_key.data(), &plain[36], kKeyBytes);
  std::memcpy(out->token.server_to_client_key.data(), &plain[68], kKeyBytes);
  std::memcpy(out->client_salt.data(), &plain[100], kSaltBytes);
  sodium_memzero(plain.data(), plain.size());
  return true;
}

std::size_t WriteDenied(DenyReason reason, const TokenNonce& nonce, const Key& key,
                        std::span<std::uint8_t> out) {
  FACECAST_CHECK(out.size() >= kDeniedBytes);
  out[0] = static_cast<std::uint8_t>(PacketType::kDenied);
  std::memcpy(&out[1], nonce.data(), kTokenNonceBytes);
  std::uint8_t ad[9];
  PutU64(ad, kProtocolId);
  ad[8] = out[0];
  const std::uint8_t plain = static_cast<std::uint8_t>(reason);
  unsigned long long len = 0;
  crypto_aead_xchacha20poly1305_ietf_encrypt(&out[25], &len, &plain, 1, ad, sizeof ad, nullptr,
                                             nonce.data(), key.data());
  return kDeniedBytes;
}

bool ReadDenied(std::span<const std::uint8_t> d, const Key& key, DenyReason* out) {
  if (d.size() != kDeniedBytes || d[0] != static_cast<std::uint8_t>(PacketType::kDenied)) return false;
  std::uint8_t ad[9];
  PutU64(ad, kProtocolId);
  ad[8] = d[0];
  std::uint8_t plain = 0;
  unsigned long long len = 0;
  if (crypto_aead_xchacha20poly1305_ietf_decrypt(&plain, &len, nullptr, &d[25], 1 + kAeadTagBytes,
                                                 ad, sizeof ad, &d[1], key.data()) != 0) {
    return false;
  }
  if (plain < 1 || plain > 3) return false;
  *out = static_cast<DenyReason>(plain);
  return true;
}

ConnectionKeys DeriveConnectionKeys(const Key& c2s_token_key, const Key& s2c_token_key,
                                    const Salt& client_salt, const ChallengeNonce& nonce) {
  std::uint8_t msg[12 + kSaltBytes + kTokenNonceBytes];
  std::memcpy(msg + 12, client_salt.data(), kSaltBytes);
  std::memcpy(msg + 12 + kSaltBytes, nonce.data(), kTokenNonceBytes);
  ConnectionKeys keys;
  std::memcpy(msg, kC2sLabel, 12);
  crypto_generichash(keys.client_to_server.data(), kKeyBytes, msg, sizeof msg, c2s_token_key.data(),
                     kKeyBytes);
  std::memcpy(msg, kS2cLabel, 12);
  crypto_generichash(keys.server_to_client.data(), kKeyBytes, msg, sizeof msg, s2c_token_key.data(),
                     kKeyBytes);
  return keys;
}

void WriteWelcome(const Welcome& w, std::span<std::uint8_t, kWelcomeBytes> out) {
  PutU16(&out[0], w.connection_id);
  out[2] = w.slot;
  out[3] = w.max_participants;
  PutU32(&out[4], w.timeout_ms);
  PutU32(&out[8], w.heartbeat_ms);
  PutU64(&out[12], w.server_time_us);
}

bool ReadWelcome(std::span<const std::uint8_t> in, Welcome* w) {
  if (in.size() != kWelcomeBytes) return false;
  w->connection_id = GetU16(&in[0]);
  w->slot = in[2];
  w->max_participants = in[3];
  w->timeout_ms = GetU32(&in[4]);
  w->heartbeat_ms = GetU32(&in[8]);
  w->server_time_us = GetU64(&in[12]);
  return w->max_participants >= 1 && w->slot < w->max_participants && w->timeout_ms > 0 &&
         w->heartbeat_ms > 0;
}

std::size_t WriteControl(std::uint16_t first_id, std::span<const RosterMessage> messages,
                         std::span<std::uint8_t> out) {
  FACECAST_CHECK(!messages.empty() && messages.size() <= kMaxControlMessagesPerPacket);
  const std::size_t size = 3 + messages.size() * kRosterMessageBytes;
  FACECAST_CHECK(out.size() >= size);
  PutU16(&out[0], first_id);
  out[2] = static_cast<std::uint8_t>(messages.size());
  for (std::size_t i = 0; i < messages.size(); ++i) {
    std::uint8_t* p = &out[3 + i * kRosterMessageBytes];
    p[0] = static_cast<std::uint8_t>(messages[i].kind);
    p[1] = messages[i].slot;
    p[2] = static_cast<std::uint8_t>(messages[i].role);
    p[3] = 0;
    PutU32(p + 4, messages[i].participant_id);
  }
  return size;
}

bool ParseRosterMessage(const std::uint8_t* p, RosterMessage* out) {
  if (p[0] < 1 || p[0] > 3) return false;
  if (p[2] != 1 && p[2] != 2) return false;
  const std::uint32_t id = GetU32(p + 4);
  if (id == 0) return false;
  out->kind = static_cast<RosterKind>(p[0]);
  out->slot = p[1];
  out->role = static_cast<Role>(p[2]);
  out->participant_id = id;
  return true;
}

AddressBytes MakeAddressBytes(std::span<const std::uint8_t> ip, bool is_v4, std::uint16_t port) {
  AddressBytes a{};
  if (is_v4) {
    FACECAST_CHECK(ip.size() == 4);
    a[10] = a[11] = 0xff;
    std::memcpy(&a[12], ip.data(), 4);
  } else {
    FACECAST_CHECK(ip.size() == 16);
    std::memcpy(a.data(), ip.data(), 16);
  }
  a[16] = static_cast<std::uint8_t>(port >> 8);
  a[17] = static_cast<std::uint8_t>(port & 0xff);
  return a;
}

}  // namespace facecast::net
