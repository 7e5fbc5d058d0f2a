// Fuzz target: every wire parser (shared/PROTOCOL.md) on arbitrary bytes. None may crash, read out
// of bounds or accept what its writer could not have written.
#include <cstring>
#include <vector>

#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"
#include "facecast/shared/status.h"

using namespace facecast::protocol;

namespace {
const Key& FixedKey() {
  static const Key key = [] {
    Key k;
    for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(i * 7 + 1);
    return k;
  }();
  return key;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool ready = InitCrypto();
  (void)ready;
  const std::span<const std::uint8_t> d(data, size);
  std::uint8_t plain[kMaxDatagramBytes + 64];
  for (bool c2s : {true, false}) {
    Header h;
    if (ReadHeader(d, c2s, &h) == DropReason::kNone) {
      FACECAST_CHECK(h.header_bytes <= size);
      if (h.sequence_bytes > 0) {
        const int n = OpenEncrypted(d, h, FixedKey(), plain);
        FACECAST_CHECK(n < 0 ||
                       static_cast<std::size_t>(n) + h.header_bytes + kAeadTagBytes == size);
      }
    }
  }
  ConnectionRequest request;
  if (ReadConnectionRequest(d, &request) == DropReason::kNone) {
    PrivateToken token;
    if (Ok(OpenPrivateToken(request.sealed_token, request.expire_unix_s, request.token_nonce,
                            FixedKey(), &token))) {
      // A layout-2 token that opens names its own session; a layout-1 one has no name.
      FACECAST_CHECK(token.layout == request.sealed_token.layout);
      FACECAST_CHECK(token.layout == TokenLayout::kV1
                         ? token.session_name.empty()
                         : SessionIdFromName(token.session_name.view()) == token.session_id);
    }
  }
  ChallengeNonce nonce;
  SealedChallenge sealed;
  for (PacketType t : {PacketType::kChallenge, PacketType::kChallengeResponse}) {
    if (ReadChallengeBytes(d, t, &nonce, &sealed) == DropReason::kNone) {
      ChallengeToken c;
      (void)Ok(OpenChallenge(nonce, sealed, FixedKey(), AddressBytes{}, &c));
    }
  }
  // The protobuf plaintexts: what a Read accepts is in range, and writing it again and reading that
  // back gives the same values (nothing accepted that our writer could not express).
  static PlaintextCodec codec;  // Reused, as the server and the engine reuse theirs.
  std::uint8_t rewritten[kMaxDatagramBytes];
  DenyReason reason;
  if (Ok(codec.ReadDenied(d, FixedKey(), &reason))) {
    FACECAST_CHECK(static_cast<int>(reason) >= 1 && static_cast<int>(reason) <= 3);
  }
  Welcome w;
  if (Ok(codec.ReadWelcome(d, &w))) {
    FACECAST_CHECK(w.slot < w.max_participants && w.timeout_ms > 0 && w.heartbeat_ms > 0);
    Welcome w2;
    FACECAST_CHECK(
        Ok(codec.ReadWelcome(std::span(rewritten, codec.WriteWelcome(w, rewritten)), &w2)));
    FACECAST_CHECK(w2.connection_id == w.connection_id && w2.slot == w.slot &&
                   w2.max_participants == w.max_participants && w2.timeout_ms == w.timeout_ms &&
                   w2.heartbeat_ms == w.heartbeat_ms && w2.server_time_us == w.server_time_us);
  }
  ControlPacket control;
  const int max_slots = size > 0 ? 1 + data[0] : 1;
  if (Ok(codec.ReadControl(d, max_slots, &control))) {
    FACECAST_CHECK(control.count >= 1 && control.count <= kMaxControlMessagesPerPacket);
    ControlPacket c2;
    const std::size_t n = codec.WriteControl(
        control.first_id, std::span(control.messages.data(), control.count), rewritten);
    FACECAST_CHECK(n <= kMaxControlBytes &&
                   Ok(codec.ReadControl(std::span(rewritten, n), max_slots, &c2)));
    FACECAST_CHECK(c2.first_id == control.first_id && c2.count == control.count);
    for (int i = 0; i < control.count; ++i) {
      const RosterMessage& m = control.messages[i];
      FACECAST_CHECK(m.participant_id != 0 && m.slot < max_slots);
      FACECAST_CHECK(c2.messages[i].kind == m.kind && c2.messages[i].slot == m.slot &&
                     c2.messages[i].role == m.role &&
                     c2.messages[i].participant_id == m.participant_id);
    }
  }
  ClientKeepalive ping;
  if (Ok(codec.ReadClientKeepalive(d, &ping))) {
    ClientKeepalive p2;
    FACECAST_CHECK(Ok(codec.ReadClientKeepalive(
        std::span(rewritten, codec.WriteClientKeepalive(ping, rewritten)), &p2)));
    FACECAST_CHECK(p2.client_time_us == ping.client_time_us &&
                   p2.next_control_id == ping.next_control_id);
  }
  ServerKeepalive pong;
  if (Ok(codec.ReadServerKeepalive(d, &pong))) {
    ServerKeepalive p2;
    FACECAST_CHECK(Ok(codec.ReadServerKeepalive(
        std::span(rewritten, codec.WriteServerKeepalive(pong, rewritten)), &p2)));
    FACECAST_CHECK(p2.echoed_client_time_us == pong.echoed_client_time_us &&
                   p2.server_time_us == pong.server_time_us);
  }
  DisconnectReason why;
  if (Ok(codec.ReadDisconnect(d, &why))) {
    FACECAST_CHECK(static_cast<int>(why) >= 1 && static_cast<int>(why) <= kDisconnectReasonCount);
  }
  auto token = ParseToken(d);
  if (token.ok()) {
    // What parses re-serialises to the same bytes (the file format has one writer).
    const auto again = SerializeToken(*token);
    const std::size_t address_at = token->sealed.layout == TokenLayout::kV1 ? 250 : 314;
    FACECAST_CHECK(again.size() == size &&
                   std::memcmp(again.data(), data, address_at + token->server_address.size()) == 0);
  }
  return 0;
}

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  InitCrypto();
  std::vector<std::vector<std::uint8_t>> seeds;
  std::uint8_t buf[kMaxDatagramBytes];
  const std::uint8_t payload[20] = {1, 2, 3};
  for (auto type : {PacketType::kFrame, PacketType::kKeepalive, PacketType::kControl}) {
    for (bool c2s : {true, false}) {
      const std::size_t n = WriteEncrypted(type, c2s, 3, 300, payload, FixedKey(), buf);
      seeds.emplace_back(buf, buf + n);
    }
  }
  // Both token layouts: requests whose sealed token opens under FixedKey(), and challenges.
  TokenRequest tr;
  tr.server_address = "127.0.0.1:40000";
  tr.session_name = "fuzz-session";
  tr.participant_id = 1;
  for (const TokenLayout layout : {TokenLayout::kV1, TokenLayout::kV2}) {
    tr.layout = layout;
    auto t = IssueToken(tr, FixedKey(), 1000);
    const ConnectionRequest r{t->expire_unix_s, t->nonce, t->sealed, {}};
    seeds.emplace_back(buf, buf + WriteConnectionRequest(r, buf));
    ChallengeToken c{};
    c.token.layout = layout;
    c.token.session_name = SessionName::From(tr.session_name);
    seeds.emplace_back(buf,
                       buf + WriteChallenge(c, ChallengeNonce{}, FixedKey(), AddressBytes{}, buf));
    const auto tb = SerializeToken(*t);
    seeds.emplace_back(tb.begin(), tb.end());
  }
  PlaintextCodec codec;
  seeds.emplace_back(
      buf, buf + codec.WriteDenied(DenyReason::kSessionFull, TokenNonce{}, FixedKey(), buf));
  RosterMessage m[2] = {{RosterKind::kJoin, 1, Role::kPublish, 5},
                        {RosterKind::kLeave, 1, Role::kPublish, 5}};
  seeds.emplace_back(buf, buf + codec.WriteControl(7, m, buf));
  Welcome w{1, 0, 4, 5000, 250, 123};
  seeds.emplace_back(buf, buf + codec.WriteWelcome(w, buf));
  seeds.emplace_back(buf, buf + codec.WriteClientKeepalive({123456789, 65535}, buf));
  seeds.emplace_back(buf, buf + codec.WriteServerKeepalive({123456789, 987654321}, buf));
  seeds.emplace_back(buf, buf + codec.WriteDisconnect(DisconnectReason::kReplaced, buf));
  return seeds;
}
