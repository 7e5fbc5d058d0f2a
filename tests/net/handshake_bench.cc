// What the session name costs the server's handshake: its work per ConnectionRequest (read, open
// the private token, seal the Challenge) and per ChallengeResponse (read, open the challenge), for
// a layout-1 token (no name) against a layout-2 one (the name, and its hash checked against the
// session id). The layout-1 rows are the baseline, in the same run.
//   build/bin/net_handshake_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only
#include <benchmark/benchmark.h>

#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"

namespace {

using namespace facecast::protocol;

struct Fixture {
  explicit Fixture(TokenLayout layout) {
    TokenRequest r;
    r.server_address = "127.0.0.1:40000";
    r.session_name = "standup-of-the-facecast-team";
    r.participant_id = 7;
    r.layout = layout;
    token = *IssueToken(r, shared, UnixNowSeconds());
    ConnectionRequest request{token.expire_unix_s, token.nonce, token.sealed, {}};
    RandomBytes(request.client_salt);
    WriteConnectionRequest(request, request_bytes);
    ChallengeToken c;
    ConnectionRequest read;
    ReadConnectionRequest(request_bytes, &read);
    OpenPrivateToken(read.sealed_token, read.expire_unix_s, read.token_nonce, shared, &c.token);
    c.token_expire_unix_s = read.expire_unix_s;
    c.client_salt = read.client_salt;
    const std::size_t n = WriteChallenge(c, ChallengeNonce{}, challenge_key, address, buffer);
    ChallengeNonce nonce;
    SealedChallenge sealed;
    ReadChallengeBytes(std::span(buffer, n), PacketType::kChallenge, &nonce, &sealed);
    response_size = WriteChallengeResponse(nonce, sealed, response);
  }
  bool ready = InitCrypto();
  Key shared = RandomKey();
  Key challenge_key = RandomKey();
  AddressBytes address = MakeAddressBytes(std::array<std::uint8_t, 4>{127, 0, 0, 1}, true, 5000);
  ConnectToken token;
  std::uint8_t request_bytes[kConnectionRequestBytes]{};
  std::uint8_t buffer[kMaxDatagramBytes]{};
  std::uint8_t response[kMaxDatagramBytes]{};
  std::size_t response_size = 0;
};

void ConnectionRequestToChallenge(benchmark::State& state) {
  Fixture f(static_cast<TokenLayout>(state.range(0)));
  for (auto _ : state) {
    ConnectionRequest r;
    benchmark::DoNotOptimize(ReadConnectionRequest(f.request_bytes, &r));
    ChallengeToken c;
    if (OpenPrivateToken(r.sealed_token, r.expire_unix_s, r.token_nonce, f.shared, &c.token) !=
        DropReason::kNone)
      state.SkipWithError("the private token did not open");
    c.token_expire_unix_s = r.expire_unix_s;
    c.client_salt = r.client_salt;
    benchmark::DoNotOptimize(
        WriteChallenge(c, ChallengeNonce{}, f.challenge_key, f.address, f.buffer));
  }
}
BENCHMARK(ConnectionRequestToChallenge)->Arg(1)->Arg(2)->ArgName("layout");

void ChallengeResponseOpened(benchmark::State& state) {
  Fixture f(static_cast<TokenLayout>(state.range(0)));
  for (auto _ : state) {
    ChallengeNonce nonce;
    SealedChallenge sealed;
    benchmark::DoNotOptimize(ReadChallengeBytes(std::span(f.response, f.response_size),
                                                PacketType::kChallengeResponse, &nonce, &sealed));
    ChallengeToken c;
    if (OpenChallenge(nonce, sealed, f.challenge_key, f.address, &c) != DropReason::kNone)
      state.SkipWithError("the challenge did not open");
    benchmark::DoNotOptimize(c);
  }
}
BENCHMARK(ChallengeResponseOpened)->Arg(1)->Arg(2)->ArgName("layout");

}  // namespace

BENCHMARK_MAIN();
