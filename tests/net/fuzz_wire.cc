// Fuzz target: every wire parser (shared/PROTOCOL.md) on arbitrary bytes. None may crash, read out of
// bounds or accept what its writer could not have written.
#include <cstring>
#include <vector>

#include "facecast/server/token.h"
#include "facecast/server/wire.h"
#include "facecast/shared/status.h"

using namespace facecast::net;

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
        FACECAST_CHECK(n < 0 || static_cast<std::size_t>(n) + h.header_bytes + kAeadTagBytes == size);
      }
    }
  }
  ConnectionRequest request;
  if (ReadConnectionRequest(d, &request) == DropReason::kNone) {
    PrivateToken token;
    (void)OpenPrivateToken(request.sealed_token, request.expire_unix_s, request.token_nonce, FixedKey(), &token);
  }
  ChallengeNonce nonce;
  std::array<std::uint8_t, kSealedChallengeBytes> sealed;
  for (PacketType t : {PacketType::kChallenge, PacketType::kChallengeResponse}) {
    if (ReadChallengeBytes(d, t, &nonce, &sealed) == DropReason::kNone) {
      ChallengeToken c;
      (void)OpenChallenge(nonce, sealed, FixedKey(), AddressBytes{}, &c);
    }
  }
  DenyReason reason;
  (void)ReadDenied(d, FixedKey(), &reason);
  Welcome w;
  if (ReadWelcome(d, &w)) FACECAST_CHECK(w.slot < w.max_participants);
  int delivered = 0;
  if (ReadControl(d, [&](std::uint16_t, const RosterMessage& m) {
        FACECAST_CHECK(m.participant_id != 0);
        ++delivered;
      })) {
    FACECAST_CHECK(delivered >= 1 && delivered <= kMaxControlMessagesPerPacket);
  } else {
    FACECAST_CHECK(delivered == 0);
  }
  auto token = ParseToken(d);
  if (token.ok()) {
    // What parses re-serialises to the same bytes (the file format has one writer).
    const auto again = SerializeToken(*token);
    FACECAST_CHECK(std::memcmp(again.data(), data, 250 + token->server_address.size()) == 0);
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
  ConnectionRequest r{};
  r.expire_unix_s = 1 << 30;
  seeds.emplace_back(buf, buf + WriteConnectionRequest(r, buf));
  ChallengeToken c{};
  seeds.emplace_back(buf, buf + WriteChallenge(c, ChallengeNonce{}, FixedKey(), AddressBytes{}, buf));
  seeds.emplace_back(buf, buf + WriteDenied(DenyReason::kSessionFull, TokenNonce{}, FixedKey(), buf));
  RosterMessage m[2] = {{RosterKind::kJoin, 1, Role::kPublish, 5}, {RosterKind::kLeave, 1, Role::kPublish, 5}};
  seeds.emplace_back(buf, buf + WriteControl(7, m, buf));
  Welcome w{1, 0, 4, 5000, 250, 123};
  std::array<std::uint8_t, kWelcomeBytes> wb;
  WriteWelcome(w, wb);
  seeds.emplace_back(wb.begin(), wb.end());
  TokenRequest tr;
  tr.server_address = "127.0.0.1:40000";
  tr.session_name = "fuzz-session";
  tr.participant_id = 1;
  auto t = IssueToken(tr, FixedKey(), 1000);
  const auto tb = SerializeToken(*t);
  seeds.emplace_back(tb.begin(), tb.end());
  return seeds;
}
