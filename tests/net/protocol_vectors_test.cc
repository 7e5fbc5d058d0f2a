// The transport test vectors in shared/PROTOCOL.md ("Test vectors" under Transport): every
// `net-<name>: <hex>` line there must equal what our code produces from the inputs the document
// lists, byte for byte, and each computed vector must be documented.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "facecast/server/token.h"
#include "facecast/server/wire.h"
#include "facecast/shared/frame_codec.h"

namespace facecast::net {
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

  PrivateToken priv{session_id, 7, Role::kPublish, 5, c2s_token, s2c_token};
  const SealedPrivateToken sealed = SealPrivateToken(priv, expire, token_nonce, shared);
  v["sealed-private-token"] = Hex(sealed);

  std::uint8_t buf[kMaxDatagramBytes];
  ConnectionRequest request{expire, token_nonce, sealed, client_salt};
  v["connection-request"] = Hex(std::span(buf, WriteConnectionRequest(request, buf)));

  ChallengeToken challenge{priv, expire, 1000000, client_salt};
  v["challenge"] = Hex(std::span(buf, WriteChallenge(challenge, challenge_nonce, challenge_key, client, buf)));

  v["denied"] = Hex(std::span(buf, WriteDenied(DenyReason::kSessionFull, challenge_nonce, s2c_token, buf)));

  const ConnectionKeys keys = DeriveConnectionKeys(c2s_token, s2c_token, client_salt, challenge_nonce);
  v["connection-key-c2s"] = Hex(keys.client_to_server);
  v["connection-key-s2c"] = Hex(keys.server_to_client);

  Welcome w{3, 1, 16, 5000, 250, 2000000};
  std::array<std::uint8_t, kWelcomeBytes> wb;
  WriteWelcome(w, wb);
  v["welcome"] = Hex(std::span(buf, WriteEncrypted(PacketType::kWelcome, false, 0, 1, wb, keys.server_to_client, buf)));

  Frame f;
  f.participant_id = 1;
  f.sequence = 1;
  f.capture_time_us = 1000000;
  std::uint8_t payload[kMaxFramePayloadBytes + 1];
  const std::size_t n = EncodeFrame(f, std::span(payload + 1, kMaxFramePayloadBytes));
  v["frame-c2s"] = Hex(std::span(buf, WriteEncrypted(PacketType::kFrame, true, 3, 1, std::span(payload + 1, n),
                                                      keys.client_to_server, buf)));
  payload[0] = 1;  // Source slot.
  v["frame-s2c"] = Hex(std::span(buf, WriteEncrypted(PacketType::kFrame, false, 0, 300, std::span(payload, n + 1),
                                                      keys.server_to_client, buf)));

  std::uint8_t ka[kClientKeepaliveBytes];
  PutU64(ka, 5000000);
  PutU16(ka + 8, 4);
  v["keepalive-c2s"] = Hex(std::span(buf, WriteEncrypted(PacketType::kKeepalive, true, 3, 2, ka, keys.client_to_server, buf)));
  std::uint8_t pong[kServerKeepaliveBytes];
  PutU64(pong, 5000000);
  PutU64(pong + 8, 5000150);
  v["keepalive-s2c"] = Hex(std::span(buf, WriteEncrypted(PacketType::kKeepalive, false, 0, 302, pong, keys.server_to_client, buf)));

  RosterMessage m[2] = {{RosterKind::kJoin, 0, Role::kPublish, 9}, {RosterKind::kJoin, 2, Role::kSubscribe, 50}};
  std::uint8_t control[64];
  const std::size_t cn = WriteControl(0, m, control);
  v["control-s2c"] = Hex(std::span(buf, WriteEncrypted(PacketType::kControl, false, 0, 301, std::span(control, cn),
                                                        keys.server_to_client, buf)));
  const std::uint8_t reason = static_cast<std::uint8_t>(DisconnectReason::kClientLeft);
  v["disconnect-c2s"] = Hex(std::span(buf, WriteEncrypted(PacketType::kDisconnect, true, 3, 3, std::span(&reason, 1),
                                                           keys.client_to_server, buf)));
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
  for (const auto& [name, hex] : documented) EXPECT_TRUE(computed.count(name)) << "unknown vector net-" << name;
  // The decrypting side: the documented client -> server frame opens with the documented key.
  const auto bytes = [](const std::string& h) {
    std::vector<std::uint8_t> b;
    for (std::size_t i = 0; i + 1 < h.size(); i += 2) b.push_back(static_cast<std::uint8_t>(std::stoi(h.substr(i, 2), nullptr, 16)));
    return b;
  };
  const auto frame = bytes(computed.at("frame-c2s"));
  const auto key_bytes = bytes(computed.at("connection-key-c2s"));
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

}  // namespace
}  // namespace facecast::net
