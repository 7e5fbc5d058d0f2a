// The shared binary framing: FNV-1a against its published vectors, exact round trips of every field
// type, the little-endian layout byte by byte, and the fault paths (every truncation, every flipped
// byte, bad magic, wrong version, trailing bytes), each message naming the source and the field.
#include "facecast/shared/binary_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace facecast {
namespace {

constexpr BinaryFormat kFormat{std::string_view("TESTFMT\0", 8), 1, ".test"};

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

TEST(Fnv1a32, MatchesPublishedTestVectors) {
  // From the FNV reference test suite (Fowler, Noll, Vo; draft-eastlake-fnv).
  EXPECT_EQ(Fnv1a32(""), 0x811c9dc5u);
  EXPECT_EQ(Fnv1a32("a"), 0xe40c292cu);
  EXPECT_EQ(Fnv1a32("b"), 0xe70c2de5u);
  EXPECT_EQ(Fnv1a32("foobar"), 0xbf9cf968u);
  EXPECT_EQ(Fnv1a32(std::string_view("\0", 1)), 0x050c5d1fu);
}

// Writes one of each field type; the same list is read back by ReadFields.
struct Fields {
  std::uint8_t u8 = 0;
  std::int8_t i8 = 0;
  std::uint16_t u16 = 0;
  std::int16_t i16 = 0;
  std::uint32_t u32 = 0;
  std::int32_t i32 = 0;
  std::uint64_t u64 = 0;
  std::int64_t i64 = 0;
  float f32 = 0;
  double f64 = 0;
  std::vector<float> floats = std::vector<float>(5);
  std::vector<std::int32_t> ints = std::vector<std::int32_t>(3);
  std::string_view name;
};

Fields Example() {
  Fields f;
  f.u8 = 0xfe;
  f.i8 = -128;
  f.u16 = 0xbeef;
  f.i16 = std::numeric_limits<std::int16_t>::min();
  f.u32 = 0xdeadbeefu;
  f.i32 = -123456789;
  f.u64 = 0x0123456789abcdefull;
  f.i64 = std::numeric_limits<std::int64_t>::min() + 7;
  f.f32 = -0.0f;
  f.f64 = std::numeric_limits<double>::denorm_min();
  f.floats = {1.5f, -std::numeric_limits<float>::infinity(), std::numeric_limits<float>::max(),
              1e-40f, 3.25f};
  f.ints = {-1, 0, std::numeric_limits<std::int32_t>::max()};
  f.name = "jawOpen";
  return f;
}

void WriteFields(const Fields& f, BinaryWriter* w) {
  w->Pod(f.u8);
  w->Pod(f.i8);
  w->Pod(f.u16);
  w->Pod(f.i16);
  w->Pod(f.u32);
  w->Pod(f.i32);
  w->Pod(f.u64);
  w->Pod(f.i64);
  w->Pod(f.f32);
  w->Pod(f.f64);
  w->PodArray(f.floats.data(), f.floats.size());
  w->PodArray(f.ints.data(), f.ints.size());
  w->Pod(static_cast<std::uint8_t>(f.name.size()));
  w->Bytes(f.name);
}

// Field names and their sizes in the order WriteFields writes them (name length 1, name 7).
const std::vector<std::pair<std::string, std::size_t>> kLayout = {
    {"u8", 1},      {"i8", 1},    {"u16", 2},         {"i16", 2}, {"u32", 4},
    {"i32", 4},     {"u64", 8},   {"i64", 8},         {"f32", 4}, {"f64", 8},
    {"floats", 20}, {"ints", 12}, {"name length", 1}, {"name", 7}};

Status ReadFields(BinaryReader* r, Fields* f) {
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->u8, "u8"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->i8, "i8"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->u16, "u16"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->i16, "i16"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->u32, "u32"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->i32, "i32"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->u64, "u64"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->i64, "i64"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->f32, "f32"));
  FACECAST_RETURN_IF_ERROR(r->Pod(&f->f64, "f64"));
  FACECAST_RETURN_IF_ERROR(r->PodArray(f->floats.data(), f->floats.size(), "floats"));
  FACECAST_RETURN_IF_ERROR(r->PodArray(f->ints.data(), f->ints.size(), "ints"));
  std::uint8_t length = 0;
  FACECAST_RETURN_IF_ERROR(r->Pod(&length, "name length"));
  FACECAST_RETURN_IF_ERROR(r->View(length, &f->name, "name"));
  return r->ExpectEnd();
}

std::string ExampleFile() {
  BinaryWriter w(kFormat);
  WriteFields(Example(), &w);
  return std::move(w).Finish();
}

// A file with a correct checksum around an arbitrary body.
std::string Framed(std::string_view body) {
  BinaryWriter w(kFormat);
  w.Bytes(body);
  return std::move(w).Finish();
}

TEST(BinaryIo, RoundTripsEveryFieldTypeExactly) {
  const std::string file = ExampleFile();
  Result<BinaryReader> r = OpenBinary(file, kFormat, "ex.test");
  ASSERT_TRUE(r.ok()) << r.message();
  Fields back;
  Status s = ReadFields(&*r, &back);
  ASSERT_TRUE(s.ok()) << s.message();
  const Fields f = Example();
  EXPECT_EQ(back.u8, f.u8);
  EXPECT_EQ(back.i8, f.i8);
  EXPECT_EQ(back.u16, f.u16);
  EXPECT_EQ(back.i16, f.i16);
  EXPECT_EQ(back.u32, f.u32);
  EXPECT_EQ(back.i32, f.i32);
  EXPECT_EQ(back.u64, f.u64);
  EXPECT_EQ(back.i64, f.i64);
  EXPECT_TRUE(std::signbit(back.f32) && back.f32 == 0.0f);
  EXPECT_EQ(back.f64, f.f64);
  EXPECT_EQ(back.floats, f.floats);
  EXPECT_EQ(back.ints, f.ints);
  EXPECT_EQ(back.name, f.name);
}

TEST(BinaryIo, LayoutIsMagicVersionLittleEndianFieldsAndChecksum) {
  BinaryWriter w(kFormat);
  w.Pod<std::uint32_t>(0x01020304u);
  w.Pod<std::int16_t>(-2);
  w.Pod<float>(1.0f);  // 0x3f800000.
  const std::uint64_t big = 0x1122334455667788ull;
  w.PodArray(&big, 1);
  EXPECT_EQ(w.size(), 8u + 4 + 4 + 2 + 4 + 8);
  const std::string file = std::move(w).Finish();
  const std::string body(
      "TESTFMT\0\x01\0\0\0\x04\x03\x02\x01\xfe\xff\0\0\x80\x3f\x88\x77\x66\x55\x44\x33\x22\x11",
      30);
  ASSERT_EQ(file.size(), body.size() + 4);
  EXPECT_EQ(file.substr(0, body.size()), body);
  const std::uint32_t sum = Fnv1a32(body);
  const std::string sum_le{static_cast<char>(sum & 0xff), static_cast<char>((sum >> 8) & 0xff),
                           static_cast<char>((sum >> 16) & 0xff), static_cast<char>(sum >> 24)};
  EXPECT_EQ(file.substr(body.size()), sum_le);
}

TEST(BinaryIo, EveryTruncatedFileIsRejectedNamingWhatWasRead) {
  const std::string file = ExampleFile();
  for (std::size_t cut = 0; cut < file.size(); ++cut) {
    Result<BinaryReader> r = OpenBinary(file.substr(0, cut), kFormat, "cut.test");
    ASSERT_FALSE(r.ok()) << "cut at " << cut;
    const std::string& m = r.message();
    EXPECT_TRUE(Contains(m, "cut.test: byte ")) << m;
    if (cut < 8) {
      EXPECT_TRUE(Contains(m, "truncated reading 'magic'")) << m;
    } else if (cut < 12) {
      EXPECT_TRUE(Contains(m, "truncated reading 'version'")) << m;
    } else if (cut < 16) {
      EXPECT_TRUE(Contains(m, "truncated reading 'checksum'")) << m;
    } else {
      EXPECT_TRUE(Contains(m, "checksum mismatch")) << m;
    }
  }
}

TEST(BinaryIo, EveryTruncatedBodyIsRejectedNamingTheFieldAndOffset) {
  // Re-framed with a valid checksum, so the field reads themselves must catch the short body.
  const std::string file = ExampleFile();
  const std::string body = file.substr(12, file.size() - 16);
  std::size_t total = 0;
  for (const auto& field : kLayout) total += field.second;
  ASSERT_EQ(body.size(), total);
  for (std::size_t cut = 0; cut < body.size(); ++cut) {
    const std::string framed = Framed(body.substr(0, cut));
    Result<BinaryReader> r = OpenBinary(framed, kFormat, "short.test");
    ASSERT_TRUE(r.ok()) << r.message();
    Fields back;
    Status s = ReadFields(&*r, &back);
    ASSERT_FALSE(s.ok()) << "cut at " << cut;
    // The field that straddles the cut, and the file offset where it starts.
    std::size_t start = 0;
    std::string name;
    for (const auto& field : kLayout) {
      if (cut < start + field.second) {
        name = field.first;
        break;
      }
      start += field.second;
    }
    const std::string expected =
        "short.test: byte " + std::to_string(12 + start) + ": truncated reading '" + name + "'";
    EXPECT_EQ(s.message().substr(0, expected.size()), expected) << s.message();
  }
}

TEST(BinaryIo, EveryFlippedByteIsRejected) {
  const std::string file = ExampleFile();
  for (std::size_t i = 0; i < file.size(); ++i) {
    std::string bad = file;
    bad[i] ^= 0x04;
    Result<BinaryReader> r = OpenBinary(bad, kFormat, "flip.test");
    ASSERT_FALSE(r.ok()) << "byte " << i;
    if (i < 8) {
      EXPECT_EQ(r.message(), "flip.test: byte 0: not a .test file (bad magic)");
    } else if (i < 12) {
      EXPECT_TRUE(Contains(r.message(), ", this build reads 1")) << r.message();
    } else {
      EXPECT_EQ(r.message(), "flip.test: byte " + std::to_string(file.size() - 4) +
                                 ": checksum mismatch (corrupt or truncated file)");
    }
  }
}

TEST(BinaryIo, NamesBadMagicWrongVersionAndTrailingBytes) {
  Result<BinaryReader> r = OpenBinary("hello, world, not ours", kFormat, "x.test");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.message(), "x.test: byte 0: not a .test file (bad magic)");
  r = OpenBinary("", kFormat, "empty.test");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.message(), "empty.test: byte 0: truncated reading 'magic'"))
      << r.message();

  const BinaryFormat v3{kFormat.magic, 3, kFormat.name};
  BinaryWriter w(v3);
  w.Pod<std::uint32_t>(7);
  const std::string newer = std::move(w).Finish();
  r = OpenBinary(newer, kFormat, "new.test");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.message(), "new.test: byte 8: version 3, this build reads 1");
  EXPECT_TRUE(OpenBinary(newer, v3, "new.test").ok());

  std::string body;
  {
    BinaryWriter tmp(kFormat);
    tmp.Pod<std::uint32_t>(7);
    tmp.Pod<std::uint16_t>(9);
    body = std::move(tmp).Finish();
  }
  r = OpenBinary(body, kFormat, "long.test");
  ASSERT_TRUE(r.ok()) << r.message();
  std::uint32_t seven = 0;
  ASSERT_TRUE(r->Pod(&seven, "seven").ok());
  EXPECT_EQ(seven, 7u);
  EXPECT_EQ(r->offset(), 16u);
  EXPECT_EQ(r->ExpectEnd().message(), "long.test: byte 16: 2 trailing bytes after the last field");
}

TEST(BinaryIo, ShortArrayReadLeavesTheDestinationUntouched) {
  const std::string framed = Framed(std::string("\x01\0\0\0\x02\0\0", 7));
  Result<BinaryReader> r = OpenBinary(framed, kFormat, "a.test");
  ASSERT_TRUE(r.ok());
  std::uint32_t values[2] = {42, 43};
  Status s = r->PodArray(values, 2, "pair");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.message(), "a.test: byte 12: truncated reading 'pair' (needs 8 bytes, 7 left)");
  EXPECT_EQ(values[0], 42u);
  EXPECT_EQ(values[1], 43u);
  EXPECT_EQ(r->remaining(), 7u);
  // A huge count cannot overflow the bounds check.
  s = r->PodArray(values, std::numeric_limits<std::size_t>::max() / 2, "huge");
  EXPECT_FALSE(s.ok());
}

}  // namespace
}  // namespace facecast
