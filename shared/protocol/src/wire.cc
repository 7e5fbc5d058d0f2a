#include "facecast/protocol/wire.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/wire_format_lite.h>
#include <sodium.h>

#include <cstring>

#include "facecast/shared/byte_stream.h"
#include "session_name_layout.h"
#include "transport.pb.h"

namespace facecast::protocol {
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
std::size_t MakeAd(std::span<const std::uint8_t> header,
                   std::uint8_t ad[8 + kMaxEncryptedHeaderBytes]) {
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
    case DropReason::kNone:
      return "none";
    case DropReason::kTooSmall:
      return "too_small";
    case DropReason::kTooLarge:
      return "too_large";
    case DropReason::kBadPrefix:
      return "bad_prefix";
    case DropReason::kBadSize:
      return "bad_size";
    case DropReason::kBadVersion:
      return "bad_version";
    case DropReason::kTokenExpired:
      return "token_expired";
    case DropReason::kTokenInvalid:
      return "token_invalid";
    case DropReason::kChallengeInvalid:
      return "challenge_invalid";
    case DropReason::kUnknownConnection:
      return "unknown_connection";
    case DropReason::kDecryptFailed:
      return "decrypt_failed";
    case DropReason::kReplayed:
      return "replayed";
    case DropReason::kRateLimited:
      return "rate_limited";
    case DropReason::kMalformed:
      return "malformed";
    case DropReason::kServerFull:
      return "server_full";
    case DropReason::kSendFailed:
      return "send_failed";
    case DropReason::kForbidden:
      return "forbidden";
    case DropReason::kUnexpected:
      return "unexpected";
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
  crypto_aead_chacha20poly1305_ietf_encrypt(&out[at], &cipher_len, plaintext.data(),
                                            plaintext.size(), ad, ad_len, nullptr, nonce,
                                            key.data());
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

// --- the fixed layouts (PROTOCOL.md, "Packets"), each one Serialize over a ByteWriter/ByteReader
namespace {

constexpr auto kProtocolIdBytes = LittleEndianBytes(kProtocolId);

// The token layout byte at the request's end: 0 for layout 1 (what every request before layout 2
// had there), 2 for layout 2. Read before the rest, since the sealed token's size depends on it.
constexpr std::size_t kRequestLayoutOffset = kConnectionRequestBytes - 1;
std::uint8_t RequestLayoutByte(TokenLayout layout) { return layout == TokenLayout::kV1 ? 0 : 2; }

template <typename Stream>
void Serialize(Stream& s, StreamRef<Stream, ConnectionRequest> r) {
  s.Constant(std::array{static_cast<std::uint8_t>(PacketType::kConnectionRequest)}, "prefix");
  s.Constant(kVersionInfo, "version info");
  s.Constant(kProtocolIdBytes, "protocol id");
  s.Uint(r.expire_unix_s, "token expire time");
  s.Bytes(r.token_nonce, "token nonce");
  s.Bytes(r.sealed_token.span(), "sealed private token");
  s.Bytes(r.client_salt, "client salt");
  s.Zeros(kRequestLayoutOffset - (49 + r.sealed_token.size() + kSaltBytes), "padding");
  s.Constant(std::array{RequestLayoutByte(r.sealed_token.layout)}, "token layout");
}

// The challenge token's plaintext (120 bytes in layout 1, 184 in layout 2), sealed inside Challenge
// and ChallengeResponse. Layout 2 is layout 1 and then the session name.
template <typename Stream>
void Serialize(Stream& s, StreamRef<Stream, ChallengeToken> c) {
  s.Uint(c.token.session_id, "session id");
  s.Uint(c.token.participant_id, "participant id");
  s.Enum(c.token.role, 1, kRoleCount, "role");
  s.Zeros(3, "padding");
  s.Uint(c.token.timeout_s, "timeout");
  s.Uint(c.token_expire_unix_s, "token expire time");
  s.Uint(c.issued_us, "issue time");
  s.Bytes(c.token.client_to_server_key, "client-to-server token key");
  s.Bytes(c.token.server_to_client_key, "server-to-client token key");
  s.Bytes(c.client_salt, "client salt");
  s.Zeros(4, "padding");
  if (c.token.layout == TokenLayout::kV1) return;
  SerializeSessionName(s, c.token.session_name);
}

// Challenge and ChallengeResponse (161 or 225 bytes): prefix, challenge nonce, sealed challenge.
struct ChallengePacket {
  ChallengeNonce nonce{};
  SealedChallenge sealed;
};
template <typename Stream>
void Serialize(Stream& s, StreamRef<Stream, ChallengePacket> p, PacketType type) {
  s.Constant(std::array{static_cast<std::uint8_t>(type)}, "prefix");
  s.Bytes(p.nonce, "challenge nonce");
  s.Bytes(p.sealed.span(), "sealed challenge token");
}

// A whole fixed-size datagram written by Serialize; FACECAST_CHECKs that it is exactly `bytes`.
template <typename T, typename... Args>
std::size_t WriteFixed(const T& value, std::size_t bytes, std::span<std::uint8_t> out,
                       Args... args) {
  FACECAST_CHECK(out.size() >= bytes);
  ByteWriter w(out.first(bytes));
  Serialize(w, value, args...);
  FACECAST_CHECK(w.ok() && w.size() == bytes);
  return bytes;
}

// The packet-level reason for a fixed-layout read that failed: the prefix (byte 0) is
// kBadPrefix, any other constant (version info, protocol id) kBadVersion.
DropReason ReadFixedError(const ByteReader& r) {
  if (r.error() == StreamError::kMismatch)
    return r.error_offset() == 0 ? DropReason::kBadPrefix : DropReason::kBadVersion;
  return DropReason::kMalformed;
}

}  // namespace

std::size_t ChallengeBytes(TokenLayout layout) {
  return layout == TokenLayout::kV1 ? kChallengeBytesV1 : kChallengeBytes;
}

std::size_t SealedChallenge::size() const {
  return layout == TokenLayout::kV1 ? kSealedChallengeBytesV1 : kSealedChallengeBytes;
}

std::size_t WriteConnectionRequest(const ConnectionRequest& r, std::span<std::uint8_t> out) {
  return WriteFixed(r, kConnectionRequestBytes, out);
}

DropReason ReadConnectionRequest(std::span<const std::uint8_t> d, ConnectionRequest* out) {
  if (d.size() != kConnectionRequestBytes) return DropReason::kBadSize;
  // Any other layout byte fails the "token layout" constant below: another version.
  out->sealed_token.layout = d[kRequestLayoutOffset] == RequestLayoutByte(TokenLayout::kV2)
                                 ? TokenLayout::kV2
                                 : TokenLayout::kV1;
  ByteReader r(d);
  Serialize(r, *out);
  return r.ok() ? DropReason::kNone : ReadFixedError(r);
}

std::size_t WriteChallenge(const ChallengeToken& c, const ChallengeNonce& nonce,
                           const Key& challenge_key, const AddressBytes& client,
                           std::span<std::uint8_t> out) {
  const TokenLayout layout = c.token.layout;
  std::array<std::uint8_t, kChallengePlainBytes> buffer{};
  const auto plain = std::span(buffer).first(layout == TokenLayout::kV1 ? kChallengePlainBytesV1
                                                                        : kChallengePlainBytes);
  WriteFixed(c, plain.size(), plain);
  ChallengePacket packet;
  packet.nonce = nonce;
  packet.sealed.layout = layout;
  const auto ad = ChallengeAd(client);
  unsigned long long len = 0;
  crypto_aead_xchacha20poly1305_ietf_encrypt(packet.sealed.bytes.data(), &len, plain.data(),
                                             plain.size(), ad.data(), ad.size(), nullptr,
                                             nonce.data(), challenge_key.data());
  sodium_memzero(buffer.data(), buffer.size());
  FACECAST_CHECK(len == packet.sealed.size());
  return WriteFixed(packet, ChallengeBytes(layout), out, PacketType::kChallenge);
}

DropReason ReadChallengeBytes(std::span<const std::uint8_t> d, PacketType expected,
                              ChallengeNonce* nonce, SealedChallenge* sealed) {
  ChallengePacket packet;
  if (d.size() == kChallengeBytes) {
    packet.sealed.layout = TokenLayout::kV2;
  } else if (d.size() == kChallengeBytesV1) {
    packet.sealed.layout = TokenLayout::kV1;
  } else {
    return DropReason::kBadSize;
  }
  ByteReader r(d);
  Serialize(r, packet, expected);
  if (!r.ok()) return ReadFixedError(r);
  *nonce = packet.nonce;
  *sealed = packet.sealed;
  return DropReason::kNone;
}

std::size_t WriteChallengeResponse(const ChallengeNonce& nonce, const SealedChallenge& sealed,
                                   std::span<std::uint8_t> out) {
  ChallengePacket packet;
  packet.nonce = nonce;
  packet.sealed = sealed;
  return WriteFixed(packet, ChallengeBytes(sealed.layout), out, PacketType::kChallengeResponse);
}

DropReason OpenChallenge(const ChallengeNonce& nonce, const SealedChallenge& sealed,
                         const Key& challenge_key, const AddressBytes& client,
                         ChallengeToken* out) {
  std::array<std::uint8_t, kChallengePlainBytes> buffer{};
  const auto plain = std::span(buffer).first(sealed.size() - kAeadTagBytes);
  const auto ad = ChallengeAd(client);
  unsigned long long len = 0;
  if (crypto_aead_xchacha20poly1305_ietf_decrypt(plain.data(), &len, nullptr, sealed.bytes.data(),
                                                 sealed.size(), ad.data(), ad.size(), nonce.data(),
                                                 challenge_key.data()) != 0) {
    return DropReason::kChallengeInvalid;
  }
  out->token.layout = sealed.layout;
  out->token.session_name = {};
  ByteReader r(plain);
  Serialize(r, *out);
  sodium_memzero(buffer.data(), buffer.size());
  return r.ok() ? DropReason::kNone : DropReason::kChallengeInvalid;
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

// --- protobuf plaintexts
// ----------------------------------------------------------------------------
namespace pb = facecast::wire;

struct PlaintextCodec::Messages {
  pb::Welcome welcome;
  pb::Control control;
  pb::ClientKeepalive client_keepalive;
  pb::ServerKeepalive server_keepalive;
  pb::Disconnect disconnect;
  pb::Denied denied;
};

namespace {

template <typename M>
std::size_t SerializeMessage(const M& m, std::span<std::uint8_t> out, std::size_t max_bytes) {
  FACECAST_CHECK(out.size() >= max_bytes);
  const std::size_t size = m.ByteSizeLong();
  FACECAST_CHECK(size <= max_bytes);
  FACECAST_CHECK(m.SerializeToArray(out.data(), static_cast<int>(size)));
  return size;
}

template <typename M>
bool Parse(std::span<const std::uint8_t> in, M* m) {
  // ParseFromArray clears the message first and reads exactly `in`: never past its end.
  return in.size() <= kMaxDatagramBytes &&
         m->ParseFromArray(in.data(), static_cast<int>(in.size()));
}

// How many times top-level field `number` occurs in `in`, counting at most `limit + 1`; -1 when
// `in` is not a well-formed sequence of fields. Walks the bytes without allocating.
int CountField(std::span<const std::uint8_t> in, int number, int limit) {
  using google::protobuf::internal::WireFormatLite;
  google::protobuf::io::CodedInputStream s(in.data(), static_cast<int>(in.size()));
  int count = 0;
  while (true) {
    const std::uint32_t tag = s.ReadTag();
    if (tag == 0) return s.ConsumedEntireMessage() ? count : -1;  // The end, or a bad tag.
    if (static_cast<int>(WireFormatLite::GetTagFieldNumber(tag)) == number && ++count > limit)
      return count;
    if (!WireFormatLite::SkipField(&s, tag)) return -1;
  }
}

bool ValidRole(int role) { return role >= 1 && role <= kRoleCount; }

}  // namespace

PlaintextCodec::PlaintextCodec() : m_(std::make_unique<Messages>()) {}
PlaintextCodec::~PlaintextCodec() = default;

std::size_t PlaintextCodec::WriteWelcome(const Welcome& w, std::span<std::uint8_t> out) {
  pb::Welcome& m = m_->welcome;
  m.Clear();  // Also drops unknown fields a previous Read kept.
  m.set_connection_id(w.connection_id);
  m.set_slot(w.slot);
  m.set_max_participants(w.max_participants);
  m.set_timeout_ms(w.timeout_ms);
  m.set_heartbeat_ms(w.heartbeat_ms);
  m.set_server_time_us(w.server_time_us);
  return SerializeMessage(m, out, kMaxWelcomeBytes);
}

DropReason PlaintextCodec::ReadWelcome(std::span<const std::uint8_t> in, Welcome* w) {
  pb::Welcome& m = m_->welcome;
  if (!Parse(in, &m)) return DropReason::kMalformed;
  if (m.connection_id() > 0xffff || m.max_participants() < 1 || m.max_participants() > 255 ||
      m.slot() >= m.max_participants() || m.timeout_ms() < 1 || m.timeout_ms() > kMaxTimeoutMs ||
      m.heartbeat_ms() < 1 || m.heartbeat_ms() > kMaxTimeoutMs) {
    return DropReason::kMalformed;
  }
  w->connection_id = static_cast<std::uint16_t>(m.connection_id());
  w->slot = static_cast<std::uint8_t>(m.slot());
  w->max_participants = static_cast<std::uint8_t>(m.max_participants());
  w->timeout_ms = m.timeout_ms();
  w->heartbeat_ms = m.heartbeat_ms();
  w->server_time_us = m.server_time_us();
  return DropReason::kNone;
}

std::size_t PlaintextCodec::WriteControl(std::uint16_t first_id,
                                         std::span<const RosterMessage> messages,
                                         std::span<std::uint8_t> out) {
  FACECAST_CHECK(!messages.empty() && messages.size() <= kMaxControlMessagesPerPacket);
  pb::Control& m = m_->control;
  m.Clear();  // Drops unknown fields a Read kept; keeps the entry objects for add_entries().
  m.set_first_id(first_id);
  for (const RosterMessage& r : messages) {
    pb::RosterEntry* e = m.add_entries();
    e->set_kind(static_cast<pb::RosterKind>(r.kind));
    e->set_slot(r.slot);
    e->set_role(static_cast<pb::Role>(r.role));
    e->set_participant_id(r.participant_id);
  }
  return SerializeMessage(m, out, kMaxControlBytes);
}

DropReason PlaintextCodec::ReadControl(std::span<const std::uint8_t> in, int max_slots,
                                       ControlPacket* out) {
  if (in.size() > kMaxDatagramBytes) return DropReason::kMalformed;
  const int count = CountField(in, pb::Control::kEntriesFieldNumber, kMaxControlMessagesPerPacket);
  if (count < 1 || count > kMaxControlMessagesPerPacket) return DropReason::kMalformed;
  pb::Control& m = m_->control;
  if (!Parse(in, &m)) return DropReason::kMalformed;
  if (m.first_id() > 0xffff || m.entries_size() != count) return DropReason::kMalformed;
  for (int i = 0; i < count; ++i) {
    const pb::RosterEntry& e = m.entries(i);
    const int kind = e.kind();
    if (kind < 1 || kind > kRosterKindCount || !ValidRole(e.role()) || e.participant_id() == 0 ||
        e.slot() >= static_cast<std::uint32_t>(max_slots)) {
      return DropReason::kMalformed;
    }
  }
  out->first_id = static_cast<std::uint16_t>(m.first_id());
  out->count = count;
  for (int i = 0; i < count; ++i) {
    const pb::RosterEntry& e = m.entries(i);
    out->messages[i] = {static_cast<RosterKind>(e.kind()), static_cast<std::uint8_t>(e.slot()),
                        static_cast<Role>(e.role()), e.participant_id()};
  }
  return DropReason::kNone;
}

std::size_t PlaintextCodec::WriteClientKeepalive(const ClientKeepalive& k,
                                                 std::span<std::uint8_t> out) {
  pb::ClientKeepalive& m = m_->client_keepalive;
  m.Clear();  // Also drops unknown fields a previous Read kept.
  m.set_client_time_us(k.client_time_us);
  m.set_next_control_id(k.next_control_id);
  return SerializeMessage(m, out, kMaxClientKeepaliveBytes);
}

DropReason PlaintextCodec::ReadClientKeepalive(std::span<const std::uint8_t> in,
                                               ClientKeepalive* out) {
  pb::ClientKeepalive& m = m_->client_keepalive;
  if (!Parse(in, &m) || m.next_control_id() > 0xffff) return DropReason::kMalformed;
  out->client_time_us = m.client_time_us();
  out->next_control_id = static_cast<std::uint16_t>(m.next_control_id());
  return DropReason::kNone;
}

std::size_t PlaintextCodec::WriteServerKeepalive(const ServerKeepalive& k,
                                                 std::span<std::uint8_t> out) {
  pb::ServerKeepalive& m = m_->server_keepalive;
  m.Clear();  // Also drops unknown fields a previous Read kept.
  m.set_echoed_client_time_us(k.echoed_client_time_us);
  m.set_server_time_us(k.server_time_us);
  return SerializeMessage(m, out, kMaxServerKeepaliveBytes);
}

DropReason PlaintextCodec::ReadServerKeepalive(std::span<const std::uint8_t> in,
                                               ServerKeepalive* out) {
  pb::ServerKeepalive& m = m_->server_keepalive;
  if (!Parse(in, &m)) return DropReason::kMalformed;
  out->echoed_client_time_us = m.echoed_client_time_us();
  out->server_time_us = m.server_time_us();
  return DropReason::kNone;
}

std::size_t PlaintextCodec::WriteDisconnect(DisconnectReason reason, std::span<std::uint8_t> out) {
  pb::Disconnect& m = m_->disconnect;
  m.Clear();  // Also drops unknown fields a previous Read kept.
  m.set_reason(static_cast<pb::DisconnectReason>(reason));
  return SerializeMessage(m, out, kMaxDisconnectBytes);
}

DropReason PlaintextCodec::ReadDisconnect(std::span<const std::uint8_t> in, DisconnectReason* out) {
  pb::Disconnect& m = m_->disconnect;
  if (!Parse(in, &m) || m.reason() < 1 || m.reason() > kDisconnectReasonCount)
    return DropReason::kMalformed;
  *out = static_cast<DisconnectReason>(m.reason());
  return DropReason::kNone;
}

std::size_t PlaintextCodec::WriteDenied(DenyReason reason, const TokenNonce& nonce, const Key& key,
                                        std::span<std::uint8_t> out) {
  FACECAST_CHECK(out.size() >= kDeniedBytes);
  pb::Denied& m = m_->denied;
  m.Clear();  // Also drops unknown fields a previous Read kept.
  m.set_reason(static_cast<pb::DenyReason>(reason));
  std::uint8_t plain[kMaxDeniedPlainBytes];
  const std::size_t plain_len = SerializeMessage(m, plain, kMaxDeniedPlainBytes);
  FACECAST_CHECK(kDeniedFramingBytes + plain_len == kDeniedBytes);
  out[0] = static_cast<std::uint8_t>(PacketType::kDenied);
  std::memcpy(&out[1], nonce.data(), kTokenNonceBytes);
  std::uint8_t ad[9];
  PutU64(ad, kProtocolId);
  ad[8] = out[0];
  unsigned long long len = 0;
  crypto_aead_xchacha20poly1305_ietf_encrypt(&out[1 + kTokenNonceBytes], &len, plain, plain_len, ad,
                                             sizeof ad, nullptr, nonce.data(), key.data());
  return 1 + kTokenNonceBytes + static_cast<std::size_t>(len);
}

DropReason PlaintextCodec::ReadDenied(std::span<const std::uint8_t> d, const Key& key,
                                      DenyReason* out) {
  if (d.size() < kDeniedFramingBytes || d.size() > kMaxDeniedBytes) return DropReason::kBadSize;
  if (d[0] != static_cast<std::uint8_t>(PacketType::kDenied)) return DropReason::kBadPrefix;
  std::uint8_t ad[9];
  PutU64(ad, kProtocolId);
  ad[8] = d[0];
  std::uint8_t plain[kMaxDeniedPlainBytes];
  unsigned long long len = 0;
  if (crypto_aead_xchacha20poly1305_ietf_decrypt(plain, &len, nullptr, &d[1 + kTokenNonceBytes],
                                                 d.size() - 1 - kTokenNonceBytes, ad, sizeof ad,
                                                 &d[1], key.data()) != 0) {
    return DropReason::kDecryptFailed;
  }
  pb::Denied& m = m_->denied;
  if (!Parse(std::span<const std::uint8_t>(plain, static_cast<std::size_t>(len)), &m) ||
      m.reason() < 1 || m.reason() > kDenyReasonCount) {
    return DropReason::kMalformed;
  }
  *out = static_cast<DenyReason>(m.reason());
  return DropReason::kNone;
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

}  // namespace facecast::protocol
