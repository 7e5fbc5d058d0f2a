// Fuzz target: the client engine's datagram path on arbitrary bytes "from the server", in every
// handshake state the bytes can drive it into. It must never crash.
#include <vector>

#include "facecast/client/engine.h"
#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"

using namespace facecast;

namespace {
protocol::ConnectToken Token() {
  protocol::InitCrypto();
  protocol::Key key{};
  protocol::TokenRequest r;
  r.server_address = "127.0.0.1:9";
  r.session_name = "fuzz";
  r.participant_id = 1;
  return *protocol::IssueToken(r, key, protocol::UnixNowSeconds());
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const protocol::ConnectToken token = Token();
  client::EngineOptions o;
  o.token = token;
  client::Engine engine(o);
  if (!engine.Open(client::SteadyNowUs()).ok()) return 0;
  // Split the input into up to 4 datagrams at 0xff 0xfe markers, so sequences of packets are tried.
  std::size_t start = 0;
  for (std::size_t i = 0; i + 1 <= size; ++i) {
    const bool cut = i + 1 < size && data[i] == 0xff && data[i + 1] == 0xfe;
    if (cut || i + 1 == size) {
      const std::size_t end = cut ? i : size;
      engine.InjectForTest(std::span(data + start, end - start), client::SteadyNowUs());
      start = end + 2;
      if (cut) ++i;
    }
  }
  client::Event e;
  while (engine.PollEvent(&e)) {
  }
  Frame f;
  (void)engine.Sample(2, client::SteadyNowUs(), &f, nullptr);
  return 0;
}

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  std::vector<std::vector<std::uint8_t>> seeds;
  std::uint8_t buf[protocol::kMaxDatagramBytes];
  // A Challenge of each token layout: 225 bytes (layout 2) and 161 (layout 1).
  for (const protocol::TokenLayout layout :
       {protocol::TokenLayout::kV2, protocol::TokenLayout::kV1}) {
    protocol::ChallengeToken c{};
    c.token.layout = layout;
    seeds.emplace_back(
        buf, buf + protocol::WriteChallenge(c, protocol::ChallengeNonce{}, protocol::Key{},
                                            protocol::AddressBytes{}, buf));
  }
  protocol::PlaintextCodec codec;
  seeds.emplace_back(
      buf, buf + codec.WriteDenied(protocol::DenyReason::kTokenExpired, protocol::TokenNonce{},
                                   Token().server_to_client_key, buf));
  std::uint8_t plain[protocol::kMaxWelcomeBytes];
  const std::size_t pn = codec.WriteWelcome({1, 0, 4, 5000, 250, 123}, plain);
  seeds.emplace_back(buf,
                     buf + protocol::WriteEncrypted(protocol::PacketType::kWelcome, false, 0, 1,
                                                    std::span(plain, pn), protocol::Key{}, buf));
  return seeds;
}
