// ByteWriter/ByteReader against bytes worked out by hand, and one Serialize body driving both.
#include "facecast/shared/byte_stream.h"

#include <gtest/gtest.h>

#include <array>
#include <string>
#include <vector>

namespace facecast {
namespace {

enum class Colour : std::uint8_t { kRed = 1, kGreen = 2 };

struct Thing {
  std::uint16_t count = 0;
  std::uint64_t stamp = 0;
  Colour colour = Colour::kRed;
  std::array<std::uint8_t, 3> key{};
  std::string name;
};

constexpr std::array<std::uint8_t, 2> kMagic = {'T', 'H'};

template <typename Stream>
void Serialize(Stream& s, StreamRef<Stream, Thing> t) {
  s.Constant(kMagic, "magic");
  s.Uint(t.count, "count");
  s.Check(t.count <= 16, "count at most 16");
  s.Uint(t.stamp, "stamp");
  s.Enum(t.colour, 1, 2, "colour");
  s.Zeros(2, "padding");
  s.Bytes(t.key, "key");
  s.String(t.name, 5, 4, "name");
}

// 2 magic + 2 count + 8 stamp + 1 colour + 2 padding + 3 key + 1 length + 5 name.
constexpr std::size_t kThingBytes = 24;

Thing Example() {
  Thing t;
  t.count = 9;
  t.stamp = 0x1122334455667788ull;
  t.colour = Colour::kGreen;
  t.key = {0xa0, 0xa1, 0xa2};
  t.name = "abc";
  return t;
}

std::vector<std::uint8_t> Bytes(const Thing& t) {
  std::vector<std::uint8_t> out(kThingBytes);
  ByteWriter w(out);
  Serialize(w, t);
  EXPECT_TRUE(w.ok()) << w.ErrorMessage();
  EXPECT_EQ(w.size(), kThingBytes);
  return out;
}

TEST(ByteStream, WritesTheLayoutLittleEndianByHand) {
  const std::vector<std::uint8_t> expected = {
      'T',  'H',                                       // magic
      0x09, 0x00,                                      // count
      0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11,  // stamp
      0x02,                                            // colour
      0x00, 0x00,                                      // padding
      0xa0, 0xa1, 0xa2,                                // key
      0x03, 'a',  'b',  'c',  0x00, 0x00};             // name, zero padded
  EXPECT_EQ(Bytes(Example()), expected);
  EXPECT_EQ(LittleEndianBytes(std::uint32_t{0x01020304}),
            (std::array<std::uint8_t, 4>{4, 3, 2, 1}));
}

TEST(ByteStream, ReadsBackWhatItWrote) {
  const std::vector<std::uint8_t> bytes = Bytes(Example());
  Thing back;
  ByteReader r(bytes);
  Serialize(r, back);
  r.ExpectEnd();
  ASSERT_TRUE(r.ok()) << r.ErrorMessage();
  EXPECT_EQ(back.count, 9);
  EXPECT_EQ(back.stamp, 0x1122334455667788ull);
  EXPECT_EQ(back.colour, Colour::kGreen);
  EXPECT_EQ(back.key, Example().key);
  EXPECT_EQ(back.name, "abc");
}

// Each corruption is reported as the right error at the offset of the field it hit.
TEST(ByteStream, ReaderNamesTheFieldAndOffsetOfTheFirstError) {
  struct Case {
    std::size_t at;
    std::uint8_t value;
    StreamError error;
    std::size_t offset;
    std::string field;
  };
  const Case cases[] = {
      {1, 'X', StreamError::kMismatch, 0, "magic"},
      {2, 17, StreamError::kOutOfRange, 2, "count at most 16"},
      {12, 3, StreamError::kOutOfRange, 12, "colour"},
      {12, 0, StreamError::kOutOfRange, 12, "colour"},
      {18, 0, StreamError::kOutOfRange, 18, "name"},
      {18, 5, StreamError::kOutOfRange, 18, "name"},
  };
  for (const Case& c : cases) {
    std::vector<std::uint8_t> bytes = Bytes(Example());
    bytes[c.at] = c.value;
    Thing back;
    ByteReader r(bytes);
    Serialize(r, back);
    EXPECT_EQ(r.error(), c.error) << c.field;
    EXPECT_EQ(r.error_offset(), c.offset) << c.field;
    EXPECT_EQ(r.error_field(), c.field);
  }
  // Padding is ignored on reading.
  std::vector<std::uint8_t> padded = Bytes(Example());
  padded[13] = 0xff;
  Thing back;
  ByteReader r(padded);
  Serialize(r, back);
  EXPECT_TRUE(r.ok());
}

TEST(ByteStream, EveryTruncationStopsInsideTheRightFieldAndNeverReadsPast) {
  const std::vector<std::uint8_t> bytes = Bytes(Example());
  // The field each prefix length ends in (by the layout's offsets above).
  const auto field_at = [](std::size_t n) -> std::size_t {
    const std::size_t starts[] = {0, 2, 4, 12, 13, 15, 18, 19};
    std::size_t start = 0;
    for (std::size_t s : starts)
      if (s <= n) start = s;
    return start;
  };
  for (std::size_t n = 0; n < kThingBytes; ++n) {
    std::vector<std::uint8_t> prefix(bytes.begin(), bytes.begin() + static_cast<long>(n));
    Thing back;
    ByteReader r(prefix);
    Serialize(r, back);
    EXPECT_EQ(r.error(), StreamError::kTruncated) << n;
    // The name is its length byte (18) and its text (19): both are "name".
    EXPECT_EQ(r.error_offset(), field_at(n)) << n;
  }
  std::vector<std::uint8_t> longer = bytes;
  longer.push_back(0);
  Thing back;
  ByteReader r(longer);
  Serialize(r, back);
  r.ExpectEnd();
  EXPECT_EQ(r.error(), StreamError::kTrailing);
  EXPECT_EQ(r.error_offset(), kThingBytes);
  EXPECT_EQ(r.ErrorMessage(), "byte 24 (end): trailing bytes");
}

TEST(ByteStream, WriterNeverWritesPastItsBuffer) {
  for (std::size_t n = 0; n < kThingBytes; ++n) {
    std::vector<std::uint8_t> out(n + 4, 0xee);
    ByteWriter w(std::span<std::uint8_t>(out.data(), n));
    Serialize(w, Example());
    EXPECT_EQ(w.error(), StreamError::kTruncated) << n;
    EXPECT_LE(w.size(), n);
    for (std::size_t i = n; i < out.size(); ++i) ASSERT_EQ(out[i], 0xee) << n;
  }
  Thing too_long = Example();
  too_long.name = "abcde";  // Longer than the reader's 4.
  std::vector<std::uint8_t> out(kThingBytes);
  ByteWriter w(out);
  Serialize(w, too_long);
  EXPECT_EQ(w.error(), StreamError::kOutOfRange);
}

TEST(ByteStream, VarintsMatchProtobufEncoding) {
  // Protobuf's documented examples: 1 -> 01, 150 -> 96 01, 300 -> ac 02; 2^64-1 takes 10 bytes.
  const std::pair<std::uint64_t, std::vector<std::uint8_t>> cases[] = {
      {1, {0x01}},
      {150, {0x96, 0x01}},
      {300, {0xac, 0x02}},
      {~0ull, {0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01}}};
  for (const auto& [value, expected] : cases) {
    std::array<std::uint8_t, 10> out{};
    ByteWriter w(out);
    w.Varint(value);
    ASSERT_TRUE(w.ok());
    EXPECT_EQ(std::vector<std::uint8_t>(out.begin(), out.begin() + static_cast<long>(w.size())),
              expected);
    ByteReader r(expected);
    std::uint64_t back = 0;
    EXPECT_EQ(r.Varint(&back), StreamError::kNone);
    EXPECT_EQ(back, value);
    EXPECT_TRUE(r.done());
  }
  const std::vector<std::uint8_t> overflow = {0xff, 0xff, 0xff, 0xff, 0xff,
                                              0xff, 0xff, 0xff, 0xff, 0x02};
  ByteReader r(overflow);
  std::uint64_t v = 0;
  EXPECT_EQ(r.Varint(&v), StreamError::kBadVarint);
}

}  // namespace
}  // namespace facecast
