// Fuzz target: the server's whole datagram path (rate limits, header, handshake, decryption, relay)
// on arbitrary bytes from a few source ports. The server must never die and never answer with more
// bytes than it was sent unless the sender authenticated.
#include <vector>

#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"
#include "facecast/server/server.h"

using namespace facecast;

namespace {
const protocol::Key& FixedKey() {
  static const protocol::Key key = [] {
    protocol::Key k{};
    k[0] = 42;
    return k;
  }();
  return key;
}
server::Server& TheServer() {
  static std::unique_ptr<server::Server> s = [] {
    protocol::InitCrypto();
    SetLogLevel(LogLevel::kOff);
    server::Config c;
    c.listen = "127.0.0.1:0";
    c.key_file = "(fuzz)";
    c.max_sessions = 4;
    c.max_participants = 4;
    c.control_queue = 16;
    c.source_rate = c.source_burst = c.handshake_rate = c.handshake_burst = 1e7;
    return std::move(server::Server::Create(c, FixedKey()).value());
  }();
  return *s;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  server::Server& s = TheServer();
  const std::uint16_t port =
      size > 0 ? static_cast<std::uint16_t>(40000 + data[size - 1] % 4) : 40000;
  const std::uint64_t out_before = s.counters().bytes_out.Get();
  const std::uint64_t accepted_before = s.counters().connections_accepted.Get();
  s.InjectForTest(std::span(data, size), port);
  if (s.counters().connections_accepted.Get() == accepted_before) {
    // No amplification: an unauthenticated datagram gets at most as many bytes back.
    FACECAST_CHECK(s.counters().bytes_out.Get() - out_before <= size);
  }
  return 0;
}

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  protocol::InitCrypto();
  std::vector<std::vector<std::uint8_t>> seeds;
  protocol::TokenRequest r;
  r.server_address = "127.0.0.1:1";
  r.session_name = "fuzz";
  r.participant_id = 1;
  std::uint8_t buf[protocol::kMaxDatagramBytes];
  // A valid request of each token layout (2 carries the session name, 1 does not).
  for (const protocol::TokenLayout layout :
       {protocol::TokenLayout::kV2, protocol::TokenLayout::kV1}) {
    r.layout = layout;
    auto token = protocol::IssueToken(r, FixedKey(), protocol::UnixNowSeconds());
    protocol::ConnectionRequest req{token->expire_unix_s, token->nonce, token->sealed, {}};
    seeds.emplace_back(buf, buf + protocol::WriteConnectionRequest(req, buf));
  }
  const std::uint8_t payload[30] = {};
  seeds.emplace_back(buf, buf + protocol::WriteEncrypted(protocol::PacketType::kFrame, true, 0, 1,
                                                         payload, protocol::Key{}, buf));
  protocol::PlaintextCodec codec;
  std::uint8_t plain[protocol::kMaxClientKeepaliveBytes];
  const std::size_t pn = codec.WriteClientKeepalive({123456, 1}, plain);
  seeds.emplace_back(buf,
                     buf + protocol::WriteEncrypted(protocol::PacketType::kKeepalive, true, 0, 1,
                                                    std::span(plain, pn), protocol::Key{}, buf));
  return seeds;
}
