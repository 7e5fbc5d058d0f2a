// Unit tests of the wire format, tokens, keys, replay window and rate limiter.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstring>
#include <filesystem>
#include <random>
#include <set>

#include "facecast/protocol/rate_limiter.h"
#include "facecast/protocol/replay_window.h"
#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"

namespace facecast::protocol {
namespace {

class Protocol : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(InitCrypto()); }
  static TokenRequest Request() {
    TokenRequest r;
    r.server_address = "127.0.0.1:40000";
    r.session_name = "room";
    r.participant_id = 7;
    r.role = Role::kSubscribe;
    r.ttl_s = 60;
    return r;
  }
};

TEST_F(Protocol, TokenSealOpenRoundTrip) {
  const Key key = RandomKey();
  Result<ConnectToken> t = IssueToken(Request(), key, 1000);
  ASSERT_TRUE(t.ok()) << t.message();
  EXPECT_EQ(t->expire_unix_s, 1060u);
  PrivateToken p;
  ASSERT_TRUE(Ok(OpenPrivateToken(t->sealed, t->expire_unix_s, t->nonce, key, &p)));
  EXPECT_EQ(p.session_id, SessionIdFromName("room"));
  EXPECT_NE(p.session_id, SessionIdFromName("room2"));
  EXPECT_EQ(p.participant_id, 7u);
  EXPECT_EQ(p.role, Role::kSubscribe);
  EXPECT_EQ(p.client_to_server_key, t->client_to_server_key);
  EXPECT_EQ(p.server_to_client_key, t->server_to_client_key);
  EXPECT_NE(p.client_to_server_key, p.server_to_client_key);
}

TEST_F(Protocol, TokenForgeryIsRejected) {
  const Key key = RandomKey();
  ConnectToken t = *IssueToken(Request(), key, 1000);
  PrivateToken p;
  // Another key.
  EXPECT_FALSE(Ok(OpenPrivateToken(t.sealed, t.expire_unix_s, t.nonce, RandomKey(), &p)));
  // An extended expiry (the expiry is in the associated data).
  EXPECT_FALSE(Ok(OpenPrivateToken(t.sealed, t.expire_unix_s + 1, t.nonce, key, &p)));
  // Any flipped bit in the sealed bytes or nonce.
  for (std::size_t i = 0; i < t.sealed.size(); i += 7) {
    SealedPrivateToken bad = t.sealed;
    bad.bytes[i] ^= 0x01;
    EXPECT_FALSE(Ok(OpenPrivateToken(bad, t.expire_unix_s, t.nonce, key, &p))) << "byte " << i;
  }
  TokenNonce nonce = t.nonce;
  nonce[3] ^= 0x80;
  EXPECT_FALSE(Ok(OpenPrivateToken(t.sealed, t.expire_unix_s, nonce, key, &p)));
}

TEST_F(Protocol, TokenFileRoundTripAndErrors) {
  const Key key = RandomKey();
  ConnectToken t = *IssueToken(Request(), key, 1234);
  const auto bytes = SerializeToken(t);
  Result<ConnectToken> back = ParseToken(bytes);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->server_address, "127.0.0.1:40000");
  EXPECT_EQ(back->session_name, "room");
  EXPECT_EQ(back->create_unix_s, 1234u);
  EXPECT_EQ(back->sealed.layout, TokenLayout::kV2);
  EXPECT_EQ(back->sealed.bytes, t.sealed.bytes);
  EXPECT_EQ(back->nonce, t.nonce);
  EXPECT_FALSE(ParseToken(std::span(bytes).first(100)).ok());
  auto bad = bytes;
  bad[0] = 'X';
  EXPECT_NE(ParseToken(bad).message().find("magic"), std::string::npos);
  bad = bytes;
  bad[248 + 64] = 9;
  EXPECT_NE(ParseToken(bad).message().find("role"), std::string::npos);
}

// Every rejected token file names the byte offset of the field at fault (PROTOCOL.md's tables), in
// both layouts: layout 2's fields after the sealed private token sit 64 bytes later.
TEST_F(Protocol, TokenFileErrorsNameTheByteOfTheField) {
  for (const TokenLayout layout : {TokenLayout::kV1, TokenLayout::kV2}) {
    SCOPED_TRACE(static_cast<int>(layout));
    TokenRequest request = Request();
    request.layout = layout;
    const auto good = SerializeToken(*IssueToken(request, RandomKey(), 1234));
    ASSERT_EQ(good.size(), layout == TokenLayout::kV1 ? 384u : 448u);
    const std::size_t d = layout == TokenLayout::kV1 ? 0 : 64;  // Shift after the sealed token.
    const auto at = [d](std::size_t offset) { return std::to_string(offset + d); };
    const std::pair<std::size_t, std::string> cases[] = {
        {0, layout == TokenLayout::kV1 ? "byte 0 (magic FCTOKEN1): unexpected bytes"
                                       : "byte 0 (magic FCTOKEN2): unexpected bytes"},
        {13, "byte 8 (version info FCAST001): unexpected bytes"},
        {16, "byte 16 (protocol id): unexpected bytes"},
        {39, "byte 32 (expire time before create time): value out of range"},
        {178 + d, "byte " + at(176) + " (timeout 1..3600 s): value out of range"},
        {248 + d, "byte " + at(248) + " (role 1 or 2): value out of range"},
        {249 + d, "byte " + at(249) + " (server address length 1..63): value out of range"},
        {314 + d, "byte " + at(314) + " (session name length 1..63): value out of range"},
    };
    for (const auto& [offset, message] : cases) {
      auto bad = good;
      bad[offset] = offset == 39 ? 0 : 0xff;  // Byte 39: the expire time's top byte 0.
      if (offset == 39) {
        for (int i = 32; i < 40; ++i) bad[i] = 0;
      }
      Result<ConnectToken> parsed = ParseToken(bad);
      ASSERT_FALSE(parsed.ok()) << offset;
      EXPECT_EQ(parsed.message(), "connect token: " + message);
    }
    auto zero_participant = good;
    for (std::size_t i = 244 + d; i < 248 + d; ++i) zero_participant[i] = 0;
    EXPECT_EQ(ParseToken(zero_participant).message(),
              "connect token: byte " + at(244) + " (participant id not 0): value out of range");
    // The trailing padding (the last 5 bytes) is ignored, as the document says.
    auto padded = good;
    padded.back() = 0x5a;
    EXPECT_TRUE(ParseToken(padded).ok());
  }
  // A size of neither layout says both sizes.
  EXPECT_EQ(ParseToken(std::vector<std::uint8_t>(100)).message(),
            "connect token: expected 448 bytes (FCTOKEN2; 384 for an older FCTOKEN1 token), got "
            "100");
}

// Layout 2 carries the session's name sealed; layout 1 tokens (made before it) still open, and
// each layout's handshake packets keep their own sizes.
TEST_F(Protocol, TokenLayoutsCarryTheNameOrNot) {
  const Key key = RandomKey();
  TokenRequest request = Request();
  request.session_name = "standup caf\xc3\xa9";
  ConnectToken t2 = *IssueToken(request, key, 1000);
  PrivateToken p;
  ASSERT_TRUE(Ok(OpenPrivateToken(t2.sealed, t2.expire_unix_s, t2.nonce, key, &p)));
  EXPECT_EQ(p.layout, TokenLayout::kV2);
  EXPECT_EQ(p.session_name.view(), "standup caf\xc3\xa9");
  EXPECT_EQ(p.session_id, SessionIdFromName("standup caf\xc3\xa9"));

  request.layout = TokenLayout::kV1;
  ConnectToken t1 = *IssueToken(request, key, 1000);
  EXPECT_EQ(t1.sealed.size(), 112u);
  Result<ConnectToken> back = ParseToken(SerializeToken(t1));
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->sealed.layout, TokenLayout::kV1);
  p.session_name = SessionName::From("stale");
  ASSERT_TRUE(Ok(OpenPrivateToken(back->sealed, t1.expire_unix_s, t1.nonce, key, &p)));
  EXPECT_EQ(p.layout, TokenLayout::kV1);
  EXPECT_TRUE(p.session_name.empty());
  EXPECT_EQ(p.session_id, SessionIdFromName("standup caf\xc3\xa9"));
  // Either layout's bytes opened as the other do not open.
  SealedPrivateToken wrong = t1.sealed;
  wrong.layout = TokenLayout::kV2;
  EXPECT_FALSE(Ok(OpenPrivateToken(wrong, t1.expire_unix_s, t1.nonce, key, &p)));
  wrong = t2.sealed;
  wrong.layout = TokenLayout::kV1;
  EXPECT_FALSE(Ok(OpenPrivateToken(wrong, t2.expire_unix_s, t2.nonce, key, &p)));

  // A layout-2 token whose name is not its session's is invalid, sealed as it may be.
  PrivateToken liar;
  liar.session_id = SessionIdFromName("room");
  liar.participant_id = 1;
  liar.session_name = SessionName::From("ceo-only");
  const SealedPrivateToken sealed = SealPrivateToken(liar, 2000, t2.nonce, key);
  EXPECT_EQ(OpenPrivateToken(sealed, 2000, t2.nonce, key, &p), DropReason::kTokenInvalid);

  // Requests and challenges: 256 bytes for both; the challenge 161 (layout 1) or 225 (layout 2).
  for (const ConnectToken* t : {&t1, &t2}) {
    const TokenLayout layout = t->sealed.layout;
    SCOPED_TRACE(static_cast<int>(layout));
    ConnectionRequest req{t->expire_unix_s, t->nonce, t->sealed, {}};
    RandomBytes(req.client_salt);
    std::uint8_t buf[kMaxDatagramBytes];
    ASSERT_EQ(WriteConnectionRequest(req, buf), kConnectionRequestBytes);
    EXPECT_EQ(buf[255], layout == TokenLayout::kV1 ? 0 : 2);
    ConnectionRequest got;
    ASSERT_EQ(ReadConnectionRequest(std::span(buf, kConnectionRequestBytes), &got),
              DropReason::kNone);
    EXPECT_EQ(got.sealed_token.layout, layout);
    EXPECT_EQ(got.client_salt, req.client_salt);
    ASSERT_TRUE(
        Ok(OpenPrivateToken(got.sealed_token, got.expire_unix_s, got.token_nonce, key, &p)));
    ChallengeToken c{p, got.expire_unix_s, 5, got.client_salt};
    const std::uint8_t ip[4] = {127, 0, 0, 1};
    const AddressBytes addr = MakeAddressBytes(ip, true, 5000);
    const Key challenge_key = RandomKey();
    const std::size_t n = WriteChallenge(c, ChallengeNonce{}, challenge_key, addr, buf);
    EXPECT_EQ(n, layout == TokenLayout::kV1 ? 161u : 225u);
    ChallengeNonce nonce;
    SealedChallenge sealed_challenge;
    ASSERT_EQ(
        ReadChallengeBytes(std::span(buf, n), PacketType::kChallenge, &nonce, &sealed_challenge),
        DropReason::kNone);
    std::uint8_t response[kMaxDatagramBytes];
    EXPECT_EQ(WriteChallengeResponse(nonce, sealed_challenge, response), n);
    ASSERT_EQ(ReadChallengeBytes(std::span(response, n), PacketType::kChallengeResponse, &nonce,
                                 &sealed_challenge),
              DropReason::kNone);
    ChallengeToken opened;
    ASSERT_TRUE(Ok(OpenChallenge(nonce, sealed_challenge, challenge_key, addr, &opened)));
    EXPECT_EQ(opened.token.layout, layout);
    EXPECT_EQ(opened.token.session_name.view(),
              layout == TokenLayout::kV1 ? "" : "standup caf\xc3\xa9");
    EXPECT_EQ(ReadChallengeBytes(std::span(buf, n - 1), PacketType::kChallenge, &nonce,
                                 &sealed_challenge),
              DropReason::kBadSize);
  }
  // A request with an unknown layout byte is another version.
  ConnectionRequest req{t2.expire_unix_s, t2.nonce, t2.sealed, {}};
  std::uint8_t buf[kConnectionRequestBytes];
  WriteConnectionRequest(req, buf);
  buf[255] = 3;
  ConnectionRequest got;
  EXPECT_EQ(ReadConnectionRequest(buf, &got), DropReason::kBadVersion);
}

// What may name a session: 1..63 bytes of UTF-8, no control, separator or bidi characters; each
// refusal names the field and says what was expected.
TEST_F(Protocol, SessionNamesAreCheckedWhenTheTokenIsMade) {
  for (const char* fine : {"standup", "room 1", "caf\xc3\xa9", "\xe6\x97\xa5\xe6\x9c\xac",
                           "\xf0\x9f\x98\x80 party", "a"}) {
    EXPECT_EQ(SessionNameError(fine), "") << fine;
  }
  EXPECT_EQ(SessionNameError(std::string(63, 'x')), "");
  const std::pair<std::string, std::string> bad[] = {
      {"", "--session: expected a name of 1 to 63 bytes, got 0"},
      {std::string(64, 'x'), "--session: expected a name of 1 to 63 bytes, got 64"},
      {"ab\xff", "--session: byte 3 of the name is not valid UTF-8 (expected a UTF-8 name)"},
      {"\xc0\xaf", "--session: byte 1 of the name is not valid UTF-8 (expected a UTF-8 name)"},
      {"x\xed\xa0\x80", "--session: byte 2 of the name is not valid UTF-8 (expected a UTF-8 name)"},
      {"\xe2\x82", "--session: byte 1 of the name is not valid UTF-8 (expected a UTF-8 name)"},
      {"a\nb",
       "--session: byte 2 of the name is the control character U+000A (expected "
       "printable characters)"},
      {"\x1b[31mred",
       "--session: byte 1 of the name is the control character U+001B (expected printable "
       "characters)"},
      {"del\x7f",
       "--session: byte 4 of the name is the control character U+007F (expected "
       "printable characters)"},
      {"c1\xc2\x85",
       "--session: byte 3 of the name is the control character U+0085 (expected "
       "printable characters)"},
      {"\xe2\x80\xae"
       "evil",
       "--session: byte 1 of the name is the control character U+202E "
       "(expected printable characters)"},
  };
  for (const auto& [name, message] : bad) EXPECT_EQ(SessionNameError(name), message);
  TokenRequest r = Request();
  r.session_name = "a\tb";
  Result<ConnectToken> t = IssueToken(r, RandomKey(), 1000);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.message().find("--session"), std::string::npos) << t.message();
}

// Log lines show a name as it is when it is printable, and every other byte as \xHH.
TEST_F(Protocol, EscapeSessionNameShowsEveryHostileByte) {
  char out[kEscapedSessionNameBytes];
  EXPECT_STREQ(EscapeSessionName("standup", out), "standup");
  EXPECT_STREQ(EscapeSessionName("caf\xc3\xa9 \xf0\x9f\x98\x80", out),
               "caf\xc3\xa9 \xf0\x9f\x98\x80");
  EXPECT_STREQ(EscapeSessionName("a\nb\rc", out), "a\\x0ab\\x0dc");
  EXPECT_STREQ(EscapeSessionName("\x1b[2J", out), "\\x1b[2J");
  EXPECT_STREQ(EscapeSessionName("it's \"x\" \\", out), "it\\x27s \\x22x\\x22 \\x5c");
  EXPECT_STREQ(EscapeSessionName("\xe2\x80\xae", out), "\\xe2\\x80\\xae");
  EXPECT_STREQ(EscapeSessionName("\xff\xc3", out), "\\xff\\xc3");
  EXPECT_STREQ(EscapeSessionName(std::string_view("a\0b", 3), out), "a\\x00b");
  // The worst case fills the buffer exactly: 63 bytes, each 4 characters.
  const std::string worst(63, '\x01');
  EXPECT_EQ(std::strlen(EscapeSessionName(worst, out)), 252u);
}

TEST_F(Protocol, TokenRequestValidation) {
  std::string why;
  TokenRequest r = Request();
  EXPECT_TRUE(r.IsValid(&why));
  r.participant_id = 0;
  EXPECT_FALSE(r.IsValid(&why));
  EXPECT_NE(why.find("--participant"), std::string::npos);
  r = Request();
  r.server_address = "nocolon";
  EXPECT_FALSE(r.IsValid(&why));
  // A placeholder copied literally from the docs is refused when the token is made, not at connect.
  r.server_address = "HOST:41700";
  EXPECT_FALSE(r.IsValid(&why));
  EXPECT_NE(why.find("--server: expected HOST:PORT"), std::string::npos) << why;
  EXPECT_NE(why.find("'HOST:41700'"), std::string::npos) << why;
  for (const char* fine : {"localhost:41700", "[::1]:41700", "10.0.0.5:41700"}) {
    r.server_address = fine;
    EXPECT_TRUE(r.IsValid(&why)) << fine << ": " << why;
  }
  r = Request();
  r.session_name = std::string(64, 'a');
  EXPECT_FALSE(r.IsValid(&why));
  EXPECT_NE(why.find("--session"), std::string::npos) << why;
}

TEST_F(Protocol, KeyFileIsOwnerOnlyAndRoundTrips) {
  const auto dir = std::filesystem::temp_directory_path() / ("fc_key_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "server.key";
  const Key key = RandomKey();
  ASSERT_TRUE(WriteKeyFile(path, key).ok());
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  Result<Key> back = ReadKeyFile(path);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(*back, key);
  ::chmod(path.c_str(), 0644);
  Result<Key> loose = ReadKeyFile(path);
  ASSERT_FALSE(loose.ok());
  EXPECT_NE(loose.message().find("644"), std::string::npos) << loose.message();
  ::chmod(path.c_str(), 0600);
  {
    std::FILE* f = std::fopen(path.c_str(), "w");
    std::fputs("abcd\n", f);
    std::fclose(f);
  }
  EXPECT_NE(ReadKeyFile(path).message().find("64 hex"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(ReplayWindowTest, AcceptsEachOnceWithinWindow) {
  ReplayWindow w;
  EXPECT_TRUE(w.Accept(1));
  EXPECT_FALSE(w.Accept(1));
  EXPECT_TRUE(w.Accept(5));
  EXPECT_TRUE(w.Accept(3));  // Reordered but new.
  EXPECT_FALSE(w.Accept(3));
  EXPECT_TRUE(w.Accept(300));
  EXPECT_FALSE(w.Check(300 - 256));  // Too old.
  EXPECT_TRUE(w.Check(300 - 255));
  EXPECT_FALSE(w.Accept(5));  // Old and outside the window now.
  EXPECT_TRUE(w.Accept(299));
  EXPECT_FALSE(w.Accept(299));
  // A jump larger than the window clears it; the new highest is taken once.
  EXPECT_TRUE(w.Accept(100000));
  EXPECT_FALSE(w.Accept(100000));
  EXPECT_TRUE(w.Accept(99999));
}

TEST(ReplayWindowTest, MatchesSetReferenceOnRandomStream) {
  std::mt19937_64 rng(12345);
  std::printf("seed 12345\n");
  ReplayWindow w;
  std::set<std::uint64_t> seen;
  std::uint64_t highest = 0;
  bool any = false;
  for (int i = 0; i < 20000; ++i) {
    const std::uint64_t base = i / 2 + 1;
    std::uint64_t s = base + (rng() % 600);
    s = s > 300 ? s - 300 : 1;
    const bool expect = !seen.count(s) && (!any || s > highest || highest - s < 256);
    ASSERT_EQ(w.Accept(s), expect) << "i=" << i << " s=" << s;
    if (expect) {
      seen.insert(s);
      if (!any || s > highest) highest = s;
      any = true;
    }
  }
}

TEST(RateLimiter, TokenBucketRefillsAtRate) {
  TokenBucket b(10.0, 5.0);  // 10/s, burst 5
  b.Reset(0);
  int taken = 0;
  for (int i = 0; i < 20; ++i) taken += b.Take(0);
  EXPECT_EQ(taken, 5);
  EXPECT_FALSE(b.Take(50'000));  // 0.5 token after 50 ms.
  EXPECT_TRUE(b.Take(100'000));  // 1 token after 100 ms.
  EXPECT_FALSE(b.Take(100'000));
  // Over 10 s at most 5 + 100 packets pass, however hard one pushes.
  taken = 0;
  for (std::uint64_t t = 100'000; t <= 10'100'000; t += 1'000) taken += b.Take(t);
  EXPECT_GE(taken, 99);
  EXPECT_LE(taken, 101);
}

TEST(RateLimiter, SourcesAreIndependent) {
  ASSERT_TRUE(InitCrypto());
  SourceRateLimiter limiter(1024, 1.0, 3.0, 42);
  std::uint8_t a[18] = {1}, b[18] = {2};
  int a_ok = 0, b_ok = 0;
  for (int i = 0; i < 100; ++i) a_ok += limiter.Allow(a, sizeof a, 1);
  for (int i = 0; i < 100; ++i) b_ok += limiter.Allow(b, sizeof b, 1);
  EXPECT_EQ(a_ok, 3);
  EXPECT_EQ(b_ok, 3);  // Flooding a did not use up b's bucket (1024 buckets: no collision here).
}

TEST_F(Protocol, EncryptedPacketRoundTripAndTamper) {
  const Key key = RandomKey();
  std::uint8_t plain[72];
  for (int i = 0; i < 72; ++i) plain[i] = static_cast<std::uint8_t>(i * 3);
  std::uint8_t out[kMaxDatagramBytes];
  for (std::uint64_t seq : {1ull, 255ull, 256ull, 70000ull, 1ull << 40, ~0ull}) {
    for (bool c2s : {true, false}) {
      const std::size_t n = WriteEncrypted(PacketType::kFrame, c2s, 513, seq, plain, key, out);
      EXPECT_EQ(n, 1 + (c2s ? 2 : 0) + SequenceBytes(seq) + 72 + kAeadTagBytes);
      Header h;
      ASSERT_EQ(ReadHeader(std::span(out, n), c2s, &h), DropReason::kNone);
      EXPECT_EQ(h.sequence, seq);
      EXPECT_EQ(h.type, PacketType::kFrame);
      if (c2s) {
        EXPECT_EQ(h.connection_id, 513);
      }
      std::uint8_t back[kMaxDatagramBytes];
      ASSERT_EQ(OpenEncrypted(std::span(out, n), h, key, back), 72);
      EXPECT_EQ(std::memcmp(back, plain, 72), 0);
      for (std::size_t i = 0; i < n; ++i) {  // Header and body are authenticated.
        out[i] ^= 0x10;
        Header h2;
        if (ReadHeader(std::span(out, n), c2s, &h2) == DropReason::kNone) {
          EXPECT_EQ(OpenEncrypted(std::span(out, n), h2, key, back), -1) << "byte " << i;
        }
        out[i] ^= 0x10;
      }
    }
  }
}

// The issue's bound: a whole frame datagram (header + largest payload + tag) is at most 96 bytes:
// client -> server for the first 2^32 packets of a connection (1.5 years at 90 Hz), server ->
// client for the first 2^40. The largest payload comes from the real codec at its largest values.
TEST_F(Protocol, FrameDatagramAtMost96Bytes) {
  Frame big;
  big.participant_id = 0xffffffffu;
  big.sequence = 0xffffffffu;
  big.capture_time_us = ~0ull;
  big.weights.fill(1.0f);
  big.head.position_m = {-32.0f, 32.0f, 31.0f};
  big.head.rotation_wxyz = {0.5f, 0.5f, 0.5f, 0.5f};
  big.flags = 63;
  std::uint8_t payload[kMaxFramePayloadBytes];
  const std::size_t n = EncodeFrame(big, payload);
  ASSERT_GT(n, 0u);
  EXPECT_EQ(n, kMaxFramePayload);
  const Key key = RandomKey();
  std::uint8_t plain[1 + kMaxFramePayload] = {};
  std::memcpy(plain + 1, payload, n);
  std::uint8_t out[kMaxDatagramBytes];
  const std::size_t c2s = WriteEncrypted(PacketType::kFrame, true, 65535, (1ull << 32) - 1,
                                         std::span(payload, n), key, out);
  const std::size_t s2c = WriteEncrypted(PacketType::kFrame, false, 0, (1ull << 40) - 1,
                                         std::span(plain, 1 + n), key, out);
  std::printf("largest frame datagram: %zu bytes client->server, %zu bytes server->client\n", c2s,
              s2c);
  EXPECT_LE(c2s, 96u);
  EXPECT_LE(s2c, 96u);
  // And a typical frame early in a connection.
  Frame typical;
  typical.participant_id = 3;
  typical.sequence = 1000;
  typical.capture_time_us = 123456789;
  typical.weights.fill(0.3f);
  const std::size_t t = EncodeFrame(typical, payload);
  std::printf(
      "typical frame: payload %zu bytes, datagram %zu bytes client->server, %zu server->client\n",
      t, WriteEncrypted(PacketType::kFrame, true, 1, 1000, std::span(payload, t), key, out),
      WriteEncrypted(PacketType::kFrame, false, 0, 5000, std::span(plain, 1 + t), key, out));
}

TEST_F(Protocol, HeaderRejectsWrongDirectionAndBadPrefix) {
  Header h;
  std::uint8_t d[40] = {};
  d[0] = static_cast<std::uint8_t>(PacketType::kControl) | (1 << 4);
  EXPECT_EQ(ReadHeader(std::span(d, 40), true, &h), DropReason::kBadPrefix);  // s->c only
  EXPECT_EQ(ReadHeader(std::span(d, 40), false, &h), DropReason::kNone);
  d[0] = 0x0f;
  EXPECT_EQ(ReadHeader(std::span(d, 40), true, &h), DropReason::kBadPrefix);
  d[0] = static_cast<std::uint8_t>(PacketType::kFrame);  // 0 sequence bytes on an encrypted type
  EXPECT_EQ(ReadHeader(std::span(d, 40), true, &h), DropReason::kBadPrefix);
  d[0] = static_cast<std::uint8_t>(PacketType::kFrame) | (9 << 4);
  EXPECT_EQ(ReadHeader(std::span(d, 40), true, &h), DropReason::kBadPrefix);
  d[0] = static_cast<std::uint8_t>(PacketType::kFrame) | (1 << 4);
  EXPECT_EQ(ReadHeader(std::span(d, 10), true, &h), DropReason::kTooSmall);
  EXPECT_EQ(ReadHeader(std::span(d, 0), true, &h), DropReason::kTooSmall);
}

TEST_F(Protocol, HandshakeRoundTripBindsAddress) {
  const Key shared = RandomKey();
  ConnectToken t = *IssueToken(Request(), shared, UnixNowSeconds());
  ConnectionRequest req;
  req.expire_unix_s = t.expire_unix_s;
  req.token_nonce = t.nonce;
  req.sealed_token = t.sealed;
  RandomBytes(req.client_salt);
  std::uint8_t buf[kMaxDatagramBytes];
  ASSERT_EQ(WriteConnectionRequest(req, buf), kConnectionRequestBytes);
  ConnectionRequest got;
  ASSERT_EQ(ReadConnectionRequest(std::span(buf, kConnectionRequestBytes), &got),
            DropReason::kNone);
  EXPECT_EQ(ReadConnectionRequest(std::span(buf, 255), &got), DropReason::kBadSize);
  PrivateToken p;
  ASSERT_TRUE(
      Ok(OpenPrivateToken(got.sealed_token, got.expire_unix_s, got.token_nonce, shared, &p)));

  const Key challenge_key = RandomKey();
  const std::uint8_t ip[4] = {127, 0, 0, 1};
  const AddressBytes addr = MakeAddressBytes(ip, true, 5000);
  ChallengeToken c{p, got.expire_unix_s, 99, got.client_salt};
  ChallengeNonce nonce;
  RandomBytes(nonce);
  const std::size_t n = WriteChallenge(c, nonce, challenge_key, addr, buf);
  EXPECT_EQ(n, kChallengeBytes);
  EXPECT_LE(n, kConnectionRequestBytes);  // No amplification.
  ChallengeNonce n2;
  SealedChallenge sealed;
  ASSERT_EQ(ReadChallengeBytes(std::span(buf, n), PacketType::kChallenge, &n2, &sealed),
            DropReason::kNone);
  ChallengeToken back;
  ASSERT_TRUE(Ok(OpenChallenge(n2, sealed, challenge_key, addr, &back)));
  EXPECT_EQ(back.token.participant_id, 7u);
  EXPECT_EQ(back.issued_us, 99u);
  EXPECT_EQ(back.client_salt, req.client_salt);
  // A response from another port does not open.
  EXPECT_FALSE(
      Ok(OpenChallenge(n2, sealed, challenge_key, MakeAddressBytes(ip, true, 5001), &back)));

  PlaintextCodec codec;
  std::uint8_t denied[kMaxDeniedBytes];
  ASSERT_EQ(codec.WriteDenied(DenyReason::kSessionFull, nonce, t.server_to_client_key, denied),
            kDeniedBytes);
  EXPECT_LE(kMaxDeniedBytes,
            kConnectionRequestBytes);  // No amplification, whatever a reader accepts.
  DenyReason reason;
  ASSERT_TRUE(
      Ok(codec.ReadDenied(std::span(denied, kDeniedBytes), t.server_to_client_key, &reason)));
  EXPECT_EQ(reason, DenyReason::kSessionFull);
  EXPECT_FALSE(
      Ok(codec.ReadDenied(std::span(denied, kDeniedBytes), t.client_to_server_key, &reason)));
  EXPECT_FALSE(
      Ok(codec.ReadDenied(std::span(denied, kDeniedBytes - 1), t.server_to_client_key, &reason)));
  denied[kDeniedBytes - 1] ^= 1;  // The tag.
  EXPECT_FALSE(
      Ok(codec.ReadDenied(std::span(denied, kDeniedBytes), t.server_to_client_key, &reason)));

  const ConnectionKeys k1 =
      DeriveConnectionKeys(p.client_to_server_key, p.server_to_client_key, req.client_salt, nonce);
  ChallengeNonce other = nonce;
  other[0] ^= 1;
  const ConnectionKeys k2 =
      DeriveConnectionKeys(p.client_to_server_key, p.server_to_client_key, req.client_salt, other);
  EXPECT_NE(k1.client_to_server, k2.client_to_server);  // Fresh keys per handshake.
  EXPECT_NE(k1.client_to_server, k1.server_to_client);
}

TEST_F(Protocol, ControlRoundTripAndMalformed) {
  PlaintextCodec codec;
  RosterMessage m[3] = {{RosterKind::kJoin, 0, Role::kPublish, 11},
                        {RosterKind::kLeave, 4, Role::kSubscribe, 12},
                        {RosterKind::kTimeout, 2, Role::kPublish, 13}};
  std::uint8_t buf[kMaxControlBytes];
  const std::size_t n = codec.WriteControl(65534, m, buf);
  // first_id 65534 (1 + 3) + three entries (2 + 6, 2 + 8, 2 + 8): the protobuf encoding.
  EXPECT_EQ(n, 4u + 8u + 10u + 10u);
  ControlPacket got;
  ASSERT_TRUE(Ok(codec.ReadControl(std::span(buf, n), 16, &got)));
  ASSERT_EQ(got.count, 3);
  EXPECT_EQ(got.first_id, 65534);
  EXPECT_EQ(static_cast<std::uint16_t>(got.first_id + 2), 0);  // Ids wrap.
  EXPECT_EQ(got.messages[1].participant_id, 12u);
  EXPECT_EQ(got.messages[1].slot, 4);
  EXPECT_EQ(got.messages[1].role, Role::kSubscribe);
  EXPECT_EQ(got.messages[2].kind, RosterKind::kTimeout);
  ControlPacket untouched;
  untouched.count = -7;
  EXPECT_FALSE(Ok(codec.ReadControl(std::span(buf, n - 1), 16, &untouched)));  // Truncated.
  EXPECT_FALSE(Ok(codec.ReadControl(std::span(buf, n), 4, &untouched)));       // Slot 4 of 4 slots.
  EXPECT_FALSE(
      Ok(codec.ReadControl(std::span(buf, std::size_t{4}), 16, &untouched)));  // No entries.
  ASSERT_EQ(buf[4], 0x12);  // Entry 0: field 2, length-delimited...
  ASSERT_EQ(buf[6], 0x08);  // ... its kind (field 1, varint) ...
  buf[7] = 9;               // ... becomes an unknown kind.
  EXPECT_FALSE(Ok(codec.ReadControl(std::span(buf, n), 16, &untouched)));
  EXPECT_EQ(untouched.count, -7);  // Nothing delivered from a malformed packet.
  // At most 16 entries per packet.
  RosterMessage many[kMaxControlMessagesPerPacket];
  for (int i = 0; i < kMaxControlMessagesPerPacket; ++i)
    many[i] = {RosterKind::kJoin, 255, Role::kSubscribe, 0xffffffffu};
  const std::size_t big = codec.WriteControl(65535, many, buf);
  EXPECT_EQ(big, kMaxControlBytes);  // Every field at its widest: the documented bound is tight.
  ASSERT_TRUE(Ok(codec.ReadControl(std::span(buf, big), 256, &got)));
  EXPECT_EQ(got.count, kMaxControlMessagesPerPacket);
}

}  // namespace
}  // namespace facecast::protocol

namespace facecast::protocol {
namespace {

TEST(KeyFingerprint, SixteenHexDigitsThatTellKeysApart) {
  ASSERT_TRUE(InitCrypto());
  const Key a = RandomKey();
  Key b = a;
  b[31] ^= 1;  // One bit.
  const std::string fa = KeyFingerprint(a);
  EXPECT_EQ(fa.size(), 16u);
  EXPECT_EQ(fa.find_first_not_of("0123456789abcdef"), std::string::npos) << fa;
  EXPECT_EQ(KeyFingerprint(a), fa);
  EXPECT_NE(KeyFingerprint(b), fa);
  // It is not the key itself.
  char first_bytes[17];
  for (std::size_t i = 0; i < 8; ++i) std::snprintf(first_bytes + 2 * i, 3, "%02x", a[i]);
  EXPECT_NE(fa, std::string(first_bytes));
}

}  // namespace
}  // namespace facecast::protocol
