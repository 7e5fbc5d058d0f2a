// The transport test vectors in shared/PROTOCOL.md ("Test vectors" under Transport): every
// `net-<name>: <hex>` line there must equal what our code produces from the inputs the document
// lists, byte for byte, and each computed vector must be documented.
#include <gtest/gtest.h>
#include <sodium.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"
#include "facecast/shared/frame_codec.h"
#include "transport.pb.h"

namespace facecast::protocol {
namespace {

template <std::size_t N>
std::array<std::uint8_t, N> Counting(std::uint8_t first) {
  std::array<std::uint8_t, N> a;
  for (std::size_t i = 0; i < N; ++i) a[i] = static_cast<std::uint8_t>(first + i);
  return a;
}

std::string Hex(std::span<const std::uint8_t> b) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (std::uint8_t x : b) {
    s += d[x >> 4];
    s += d[x & 15];
  }
  return s;
}

std::vector<std::uint8_t> Bytes(const std::string& h) {
  std::vector<std::uint8_t> b;
  for (std::size_t i = 0; i + 1 < h.size(); i += 2) {
    b.push_back(static_cast<std::uint8_t>(std::stoi(h.substr(i, 2), nullptr, 16)));
  }
  return b;
}

// The private token's plaintext, opened by libsodium directly with the associated data PROTOCOL.md
// describes (version info | protocol id | expire time), not by OpenPrivateToken.
std::vector<std::uint8_t> OpenWithLibsodium(std::span<const std::uint8_t> sealed,
                                            std::uint64_t expire, const TokenNonce& nonce,
                                            const Key& key) {
  std::uint8_t ad[24] = {'F', 'C', 'A', 'S', 'T', '0', '0', '1'};
  PutU64(ad + 8, 0x4641434543415354ull);
  PutU64(ad + 16, expire);
  std::vector<std::uint8_t> plain(sealed.size() - crypto_aead_xchacha20poly1305_ietf_ABYTES);
  unsigned long long n = 0;
  if (crypto_aead_xchacha20poly1305_ietf_decrypt(plain.data(), &n, nullptr, sealed.data(),
                                                 sealed.size(), ad, sizeof ad, nonce.data(),
                                                 key.data()) != 0) {
    plain.clear();
  }
  return plain;
}

// The inputs as PROTOCOL.md lists them.
std::map<std::string, std::string> Compute() {
  std::map<std::string, std::string> v;
  const Key shared = Counting<32>(0x00);
  const TokenNonce token_nonce = Counting<24>(0x40);
  const std::uint64_t expire = 1893456000;
  const Key c2s_token = Counting<32>(0xa0), s2c_token = Counting<32>(0xc0);
  const Salt client_salt = Counting<16>(0xe0);
  const Key challenge_key = Counting<32>(0x80);
  const ChallengeNonce challenge_nonce = Counting<24>(0x60);
  const std::uint8_t ip[4] = {127, 0, 0, 1};
  const AddressBytes client = MakeAddressBytes(ip, true, 50000);

  const std::uint64_t session_id = SessionIdFromName("demo");
  std::uint8_t sid[8];
  PutU64(sid, session_id);
  v["session-id"] = Hex(sid);

  // Layout 1 (FCTOKEN1): the vectors from before layout 2, unchanged.
  PrivateToken priv{session_id, 7, Role::kPublish, 5, c2s_token, s2c_token, {}, TokenLayout::kV1};
  const SealedPrivateToken sealed = SealPrivateToken(priv, expire, token_nonce, shared);
  v["sealed-private-token"] = Hex(sealed.span());

  std::uint8_t buf[kMaxDatagramBytes];
  ConnectionRequest request{expire, token_nonce, sealed, client_salt};
  v["connection-request"] = Hex(std::span(buf, WriteConnectionRequest(request, buf)));

  ChallengeToken challenge{priv, expire, 1000000, client_salt};
  v["challenge"] =
      Hex(std::span(buf, WriteChallenge(challenge, challenge_nonce, challenge_key, client, buf)));

  // Layout 2 (FCTOKEN2): the same inputs, and the session's name "demo" in the private token.
  PrivateToken priv2 = priv;
  priv2.layout = TokenLayout::kV2;
  priv2.session_name = SessionName::From("demo");
  const SealedPrivateToken sealed2 = SealPrivateToken(priv2, expire, token_nonce, shared);
  v["v2-sealed-private-token"] = Hex(sealed2.span());
  v["v2-plain-private-token"] = Hex(OpenWithLibsodium(sealed2.span(), expire, token_nonce, shared));
  ConnectionRequest request2{expire, token_nonce, sealed2, client_salt};
  v["v2-connection-request"] = Hex(std::span(buf, WriteConnectionRequest(request2, buf)));
  ChallengeToken challenge2{priv2, expire, 1000000, client_salt};
  v["v2-challenge"] =
      Hex(std::span(buf, WriteChallenge(challenge2, challenge_nonce, challenge_key, client, buf)));
  ConnectToken file;
  file.create_unix_s = expire - 3600;
  file.expire_unix_s = expire;
  file.nonce = token_nonce;
  file.sealed = sealed2;
  file.timeout_s = 5;
  file.client_to_server_key = c2s_token;
  file.server_to_client_key = s2c_token;
  file.participant_id = 7;
  file.role = Role::kPublish;
  file.server_address = "127.0.0.1:40000";
  file.session_name = "demo";
  v["v2-token-file"] = Hex(SerializeToken(file));

  PlaintextCodec codec;
  v["denied"] = Hex(
      std::span(buf, codec.WriteDenied(DenyReason::kSessionFull, challenge_nonce, s2c_token, buf)));

  const ConnectionKeys keys =
      DeriveConnectionKeys(c2s_token, s2c_token, client_salt, challenge_nonce);
  v["connection-key-c2s"] = Hex(keys.client_to_server);
  v["connection-key-s2c"] = Hex(keys.server_to_client);

  Welcome w{3, 1, 16, 5000, 250, 2000000};
  std::uint8_t plain[kMaxDatagramBytes];
  // Each encrypted control packet: its protobuf plaintext (`plain-<name>`) and the datagram.
  const auto both = [&](const std::string& name, PacketType type, bool c2s, std::uint64_t sequence,
                        std::size_t plain_len, const Key& key) {
    v["plain-" + name] = Hex(std::span(plain, plain_len));
    v[name] = Hex(std::span(buf, WriteEncrypted(type, c2s, c2s ? 3 : 0, sequence,
                                                std::span(plain, plain_len), key, buf)));
  };
  both("welcome", PacketType::kWelcome, false, 1, codec.WriteWelcome(w, plain),
       keys.server_to_client);

  Frame f;
  f.participant_id = 1;
  f.sequence = 1;
  f.capture_time_us = 1000000;
  std::uint8_t payload[kMaxFramePayloadBytes + 1];
  const std::size_t n = EncodeFrame(f, std::span(payload + 1, kMaxFramePayloadBytes));
  v["frame-c2s"] =
      Hex(std::span(buf, WriteEncrypted(PacketType::kFrame, true, 3, 1, std::span(payload + 1, n),
                                        keys.client_to_server, buf)));
  payload[0] = 1;  // Source slot.
  v["frame-s2c"] =
      Hex(std::span(buf, WriteEncrypted(PacketType::kFrame, false, 0, 300,
                                        std::span(payload, n + 1), keys.server_to_client, buf)));

  both("keepalive-c2s", PacketType::kKeepalive, true, 2,
       codec.WriteClientKeepalive({5000000, 4}, plain), keys.client_to_server);
  both("keepalive-s2c", PacketType::kKeepalive, false, 302,
       codec.WriteServerKeepalive({5000000, 5000150}, plain), keys.server_to_client);
  both("heartbeat-s2c", PacketType::kKeepalive, false, 303,
       codec.WriteServerKeepalive({0, 5000250}, plain), keys.server_to_client);

  RosterMessage m[2] = {{RosterKind::kJoin, 0, Role::kPublish, 9},
                        {RosterKind::kJoin, 2, Role::kSubscribe, 50}};
  both("control-s2c", PacketType::kControl, false, 301, codec.WriteControl(0, m, plain),
       keys.server_to_client);
  both("disconnect-c2s", PacketType::kDisconnect, true, 3,
       codec.WriteDisconnect(DisconnectReason::kClientLeft, plain), keys.client_to_server);
  return v;
}

TEST(TransportVectors, DocumentMatchesCodeByteForByte) {
  ASSERT_TRUE(InitCrypto());
  const auto computed = Compute();
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  ASSERT_NE(source, nullptr) << "run through ctest";
  std::ifstream in(std::filesystem::path(source) / "shared/PROTOCOL.md");
  ASSERT_TRUE(in) << "shared/PROTOCOL.md";
  std::map<std::string, std::string> documented;
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("net-", 0) != 0) continue;
    const auto colon = line.find(": ");
    ASSERT_NE(colon, std::string::npos) << line;
    documented[line.substr(4, colon - 4)] = line.substr(colon + 2);
  }
  for (const auto& [name, hex] : computed) {
    const auto it = documented.find(name);
    if (it == documented.end()) {
      ADD_FAILURE() << "PROTOCOL.md lacks the vector, add: net-" << name << ": " << hex;
      continue;
    }
    EXPECT_EQ(it->second, hex) << "net-" << name;
  }
  for (const auto& [name, hex] : documented)
    EXPECT_TRUE(computed.count(name)) << "unknown vector net-" << name;
  // The decrypting side: the documented client -> server frame opens with the documented key.
  const auto frame = Bytes(computed.at("frame-c2s"));
  const auto key_bytes = Bytes(computed.at("connection-key-c2s"));
  Key key;
  std::copy(key_bytes.begin(), key_bytes.end(), key.begin());
  Header h;
  ASSERT_EQ(ReadHeader(frame, true, &h), DropReason::kNone);
  EXPECT_EQ(h.connection_id, 3);
  EXPECT_EQ(h.sequence, 1u);
  std::uint8_t plain[kMaxDatagramBytes];
  const int n = OpenEncrypted(frame, h, key, plain);
  ASSERT_GT(n, 0);
  Frame f;
  ASSERT_EQ(DecodeFrame(std::span(plain, n), &f), DecodeError::kNone);
  EXPECT_EQ(f.capture_time_us, 1000000u);
}

// Layout 2 byte for byte, checked against the document's tables rather than our reader: the private
// token is layout 1's 96 bytes and then the name; the request moves the salt after the longer
// sealed token and says "2" in its last byte; the challenge grows by the name, staying below the
// request.
TEST(TransportVectors, LayoutTwoIsLayoutOneAndTheName) {
  ASSERT_TRUE(InitCrypto());
  const auto v = Compute();
  const Key shared = Counting<32>(0x00);
  const TokenNonce nonce = Counting<24>(0x40);
  const auto plain1 =
      OpenWithLibsodium(Bytes(v.at("sealed-private-token")), 1893456000, nonce, shared);
  const auto plain2 = Bytes(v.at("v2-plain-private-token"));
  ASSERT_EQ(plain1.size(), 96u);
  ASSERT_EQ(plain2.size(), 160u);
  EXPECT_TRUE(std::equal(plain1.begin(), plain1.end(), plain2.begin()));
  EXPECT_EQ(plain2[96], 4);  // The name's length, then the name, then zeros.
  EXPECT_EQ(std::string(plain2.begin() + 97, plain2.begin() + 101), "demo");
  EXPECT_TRUE(std::all_of(plain2.begin() + 101, plain2.end(), [](auto b) { return b == 0; }));

  const auto request1 = Bytes(v.at("connection-request"));
  const auto request2 = Bytes(v.at("v2-connection-request"));
  ASSERT_EQ(request1.size(), 256u);
  ASSERT_EQ(request2.size(), 256u);
  EXPECT_EQ(request1[255], 0);
  EXPECT_EQ(request2[255], 2);
  EXPECT_TRUE(std::equal(request1.begin(), request1.begin() + 49, request2.begin()));
  const auto sealed2 = Bytes(v.at("v2-sealed-private-token"));
  ASSERT_EQ(sealed2.size(), 176u);
  EXPECT_TRUE(std::equal(sealed2.begin(), sealed2.end(), request2.begin() + 49));
  const auto salt = Counting<16>(0xe0);
  EXPECT_TRUE(std::equal(salt.begin(), salt.end(), request2.begin() + 225));
  EXPECT_TRUE(
      std::all_of(request2.begin() + 241, request2.begin() + 255, [](auto b) { return b == 0; }));
  EXPECT_EQ(Bytes(v.at("challenge")).size(), 161u);
  EXPECT_EQ(Bytes(v.at("v2-challenge")).size(), 225u);

  const auto file = Bytes(v.at("v2-token-file"));
  ASSERT_EQ(file.size(), 448u);
  EXPECT_EQ(std::string(file.begin(), file.begin() + 8), "FCTOKEN2");
  EXPECT_TRUE(std::equal(sealed2.begin(), sealed2.end(), file.begin() + 64));
  EXPECT_EQ(file[240], 5);   // Timeout.
  EXPECT_EQ(file[308], 7);   // Participant id.
  EXPECT_EQ(file[312], 1);   // Role.
  EXPECT_EQ(file[313], 15);  // "127.0.0.1:40000"
  EXPECT_EQ(file[378], 4);   // "demo"
  EXPECT_EQ(std::string(file.begin() + 379, file.begin() + 383), "demo");
}

// Every encrypted control vector opens to its plain- vector, and every plain- vector is the
// protobuf message PROTOCOL.md says it is, read here by libprotobuf (not by our codec) field by
// field.
TEST(TransportVectors, PlaintextsAreTheDocumentedProtobufMessages) {
  ASSERT_TRUE(InitCrypto());
  const auto v = Compute();
  const ConnectionKeys keys = DeriveConnectionKeys(Counting<32>(0xa0), Counting<32>(0xc0),
                                                   Counting<16>(0xe0), Counting<24>(0x60));
  for (const char* name : {"welcome", "keepalive-c2s", "keepalive-s2c", "heartbeat-s2c",
                           "control-s2c", "disconnect-c2s"}) {
    const bool c2s = std::string(name).find("c2s") != std::string::npos;
    const auto datagram = Bytes(v.at(name));
    Header h;
    ASSERT_EQ(ReadHeader(datagram, c2s, &h), DropReason::kNone) << name;
    std::uint8_t plain[kMaxDatagramBytes];
    const int n =
        OpenEncrypted(datagram, h, c2s ? keys.client_to_server : keys.server_to_client, plain);
    ASSERT_GE(n, 0) << name;
    EXPECT_EQ(Hex(std::span(plain, static_cast<std::size_t>(n))),
              v.at(std::string("plain-") + name))
        << name;
  }
  const auto parse = [&](const std::string& name, google::protobuf::MessageLite* m) {
    const auto b = Bytes(v.at("plain-" + name));
    EXPECT_TRUE(m->ParseFromArray(b.data(), static_cast<int>(b.size()))) << name;
  };
  wire::Welcome w;
  parse("welcome", &w);
  EXPECT_EQ(w.connection_id(), 3u);
  EXPECT_EQ(w.slot(), 1u);
  EXPECT_EQ(w.max_participants(), 16u);
  EXPECT_EQ(w.timeout_ms(), 5000u);
  EXPECT_EQ(w.heartbeat_ms(), 250u);
  EXPECT_EQ(w.server_time_us(), 2000000u);
  wire::ClientKeepalive ping;
  parse("keepalive-c2s", &ping);
  EXPECT_EQ(ping.client_time_us(), 5000000u);
  EXPECT_EQ(ping.next_control_id(), 4u);
  wire::ServerKeepalive pong, beat;
  parse("keepalive-s2c", &pong);
  EXPECT_EQ(pong.echoed_client_time_us(), 5000000u);
  EXPECT_EQ(pong.server_time_us(), 5000150u);
  parse("heartbeat-s2c", &beat);
  EXPECT_EQ(beat.echoed_client_time_us(), 0u);
  EXPECT_EQ(beat.server_time_us(), 5000250u);
  wire::Control c;
  parse("control-s2c", &c);
  EXPECT_EQ(c.first_id(), 0u);
  ASSERT_EQ(c.entries_size(), 2);
  EXPECT_EQ(c.entries(0).kind(), wire::ROSTER_JOIN);
  EXPECT_EQ(c.entries(0).slot(), 0u);
  EXPECT_EQ(c.entries(0).role(), wire::ROLE_PUBLISH);
  EXPECT_EQ(c.entries(0).participant_id(), 9u);
  EXPECT_EQ(c.entries(1).slot(), 2u);
  EXPECT_EQ(c.entries(1).role(), wire::ROLE_SUBSCRIBE);
  EXPECT_EQ(c.entries(1).participant_id(), 50u);
  wire::Disconnect d;
  parse("disconnect-c2s", &d);
  EXPECT_EQ(d.reason(), wire::DISCONNECT_CLIENT_LEFT);
  // The Denied vector: fixed framing (41 bytes) around the sealed Denied message.
  const auto denied = Bytes(v.at("denied"));
  ASSERT_EQ(denied.size(), kDeniedBytes);
  PlaintextCodec codec;
  DenyReason reason;
  ASSERT_TRUE(Ok(codec.ReadDenied(denied, Counting<32>(0xc0), &reason)));
  EXPECT_EQ(reason, DenyReason::kSessionFull);
}

}  // namespace
}  // namespace facecast::protocol
