// The client engine on datagrams injected "from the server" (no server needed): every drop is
// counted under its protocol::DropReason, as the server counts its own.
#include "facecast/client/engine.h"

#include <gtest/gtest.h>

#include <vector>

#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"

namespace facecast::client {
namespace {

using protocol::DropReason;
using protocol::PacketType;

class EngineDrops : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(protocol::InitCrypto());
    protocol::TokenRequest r;
    r.server_address = "127.0.0.1:9";  // Nothing is sent: the test never calls Update().
    r.session_name = "drops";
    r.participant_id = 1;
    token_ = *protocol::IssueToken(r, protocol::RandomKey(), protocol::UnixNowSeconds());
  }
  std::uint64_t Count(const Engine& e, DropReason why) const {
    return e.stats().dropped_by_reason[static_cast<std::size_t>(why)];
  }
  std::vector<std::uint8_t> Challenge() const {
    std::vector<std::uint8_t> out(protocol::kMaxDatagramBytes);
    protocol::ChallengeToken c{};
    out.resize(protocol::WriteChallenge(c, protocol::ChallengeNonce{}, protocol::RandomKey(),
                                        protocol::AddressBytes{}, out));
    return out;
  }
  std::vector<std::uint8_t> Encrypted(PacketType type, const protocol::Key& key) const {
    std::vector<std::uint8_t> out(protocol::kMaxDatagramBytes);
    const std::uint8_t plain[2] = {0x08, 0x01};
    out.resize(protocol::WriteEncrypted(type, false, 0, 1, plain, key, out));
    return out;
  }
  protocol::ConnectToken token_;
};

TEST_F(EngineDrops, EachRejectedDatagramIsCountedUnderItsReason) {
  EngineOptions o;
  o.token = token_;
  Engine engine(o);
  ASSERT_TRUE(engine.Open(SteadyNowUs()).ok());
  ASSERT_EQ(engine.state(), State::kConnecting);
  const std::uint64_t now = SteadyNowUs();

  engine.InjectForTest({}, now);
  EXPECT_EQ(Count(engine, DropReason::kTooSmall), 1u);
  const std::uint8_t unknown_type[] = {0x0f, 0, 0};
  engine.InjectForTest(unknown_type, now);
  const std::uint8_t wrong_direction[] = {0x00};  // A ConnectionRequest travels c->s only.
  engine.InjectForTest(wrong_direction, now);
  EXPECT_EQ(Count(engine, DropReason::kBadPrefix), 2u);
  std::vector<std::uint8_t> short_challenge = Challenge();
  short_challenge.pop_back();
  engine.InjectForTest(short_challenge, now);
  EXPECT_EQ(Count(engine, DropReason::kBadSize), 1u);
  // An encrypted packet before the handshake finished, and a Denied under another key.
  engine.InjectForTest(Encrypted(PacketType::kWelcome, protocol::RandomKey()), now);
  EXPECT_EQ(Count(engine, DropReason::kUnexpected), 1u);
  std::vector<std::uint8_t> denied(protocol::kDeniedBytes);
  protocol::PlaintextCodec codec;
  codec.WriteDenied(protocol::DenyReason::kSessionFull, protocol::TokenNonce{},
                    protocol::RandomKey(), denied);
  engine.InjectForTest(denied, now);
  EXPECT_EQ(Count(engine, DropReason::kDecryptFailed), 1u);
  EXPECT_EQ(engine.state(), State::kConnecting);  // None of it moved the handshake on.

  // A well-formed Challenge is taken; a second one is no longer expected.
  engine.InjectForTest(Challenge(), now);
  EXPECT_EQ(engine.state(), State::kChallenged);
  engine.InjectForTest(Challenge(), now);
  EXPECT_EQ(Count(engine, DropReason::kUnexpected), 2u);
  // A Welcome that does not open under this connection's keys.
  engine.InjectForTest(Encrypted(PacketType::kWelcome, protocol::RandomKey()), now);
  EXPECT_EQ(Count(engine, DropReason::kDecryptFailed), 2u);

  std::uint64_t sum = 0;
  for (std::uint64_t n : engine.stats().dropped_by_reason) sum += n;
  EXPECT_EQ(sum, engine.stats().dropped);
  EXPECT_EQ(engine.stats().dropped, 8u);
  EXPECT_EQ(Count(engine, DropReason::kNone), 0u);
}

}  // namespace
}  // namespace facecast::client
