// Bounded byte streams: the one way Facecast writes and reads a fixed binary layout.
//
// A layout is written once, as a function template over the stream, and that one function both
// writes and reads it (the yojimbo/netcode "serialize" idiom), so the field order, sizes and
// offsets cannot drift apart between a writer and its reader:
//
//   template <typename Stream>
//   void Serialize(Stream& s, StreamRef<Stream, Thing> t) {   // const Thing& when writing
//     s.Constant(kMagic, "magic");
//     s.Uint(t.count, "count");           // little-endian, sizeof the field
//     s.Check(t.count <= 16, "count");    // readers reject it (kOutOfRange); writers ignore it
//     s.Bytes(t.key, "key");
//     s.Zeros(4, "padding");              // writers write zeros; readers skip the bytes
//   }
//   ByteWriter w(out);  Serialize(w, thing);           w.ok(), w.size()
//   ByteReader r(in);   Serialize(r, thing);  r.ExpectEnd();   r.error(), r.error_offset()
//
// Both streams are bounded by the span they were given: a writer never writes past it, a reader
// never reads past it. The first error sticks (later fields do nothing) and records the byte
// offset and the name of the field where it happened. The frame codec (frame_codec.cc) writes and
// reads its protobuf varints and fixed fields with the same classes. Nothing here allocates.
// Thread-safety: none; a stream is a cheap value owned by one thread.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>

namespace facecast {

// Why a stream stopped. One error type for every fixed-layout read in the project.
enum class StreamError : std::uint8_t {
  kNone = 0,
  kTruncated,   // Reading: the bytes ended inside a field. Writing: the buffer is full.
  kBadVarint,   // A varint longer than 10 bytes or overflowing 64 bits.
  kMismatch,    // A constant field (prefix, magic, version) holds other bytes.
  kOutOfRange,  // A field's value is outside its documented range.
  kTrailing,    // Bytes left after the last field (ExpectEnd).
};
inline constexpr int kStreamErrorCount = 6;
std::string_view ToString(StreamError error);

class ByteWriter;
// The type a Serialize body takes its object as: `const T&` for a writer, `T&` for a reader.
template <typename Stream, typename T>
using StreamRef = std::conditional_t<std::is_same_v<Stream, ByteWriter>, const T&, T&>;

// Little-endian bytes of an unsigned integer, for constant fields.
template <typename T>
constexpr std::array<std::uint8_t, sizeof(T)> LittleEndianBytes(T value) {
  static_assert(std::is_unsigned_v<T>);
  std::array<std::uint8_t, sizeof(T)> bytes{};
  for (std::size_t i = 0; i < sizeof(T); ++i)
    bytes[i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(value) >> (8 * i));
  return bytes;
}

// Shared bookkeeping: position, the first error and where it happened.
class ByteStream {
 public:
  bool ok() const { return error_ == StreamError::kNone; }
  StreamError error() const { return error_; }
  std::size_t error_offset() const { return error_offset_; }  // Offset of the failing field.
  const char* error_field() const { return error_field_; }
  std::size_t size() const { return pos_; }  // Bytes written or read so far.
  // "byte 248 (role): value out of range", for messages that name the source first.
  std::string ErrorMessage() const;

 protected:
  explicit ByteStream(std::size_t capacity) : capacity_(capacity) {}
  // Starts a field of `n` bytes; false (recording kTruncated) when it does not fit.
  bool Begin(std::size_t n, const char* what) {
    if (!ok()) return false;
    field_start_ = pos_;
    field_ = what;
    if (capacity_ - pos_ < n) {
      Fail(StreamError::kTruncated);
      return false;
    }
    return true;
  }
  void Fail(StreamError error) {
    if (!ok()) return;
    error_ = error;
    error_offset_ = field_start_;
    error_field_ = field_;
  }

  std::size_t capacity_ = 0;
  std::size_t pos_ = 0;
  std::size_t field_start_ = 0;
  const char* field_ = "";
  StreamError error_ = StreamError::kNone;
  std::size_t error_offset_ = 0;
  const char* error_field_ = "";
};

class ByteWriter : public ByteStream {
 public:
  explicit ByteWriter(std::span<std::uint8_t> out) : ByteStream(out.size()), out_(out.data()) {}

  template <typename T>
  void Uint(T value, const char* what = "") {
    static_assert(std::is_unsigned_v<T>, "fixed-layout integers are unsigned");
    if (!Begin(sizeof(T), what)) return;
    for (std::size_t i = 0; i < sizeof(T); ++i)
      out_[pos_++] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(value) >> (8 * i));
  }
  // An enum stored as its unsigned underlying type; [first, last] is the reader's valid range.
  template <typename E>
  void Enum(E value, int /*first*/, int /*last*/, const char* what = "") {
    Uint(static_cast<std::make_unsigned_t<std::underlying_type_t<E>>>(value), what);
  }
  void Bytes(std::span<const std::uint8_t> bytes, const char* what = "") {
    if (!Begin(bytes.size(), what)) return;
    if (!bytes.empty()) std::memcpy(out_ + pos_, bytes.data(), bytes.size());
    pos_ += bytes.size();
  }
  void Constant(std::span<const std::uint8_t> bytes, const char* what = "") { Bytes(bytes, what); }
  void Zeros(std::size_t n, const char* what = "") {
    if (!Begin(n, what)) return;
    std::memset(out_ + pos_, 0, n);
    pos_ += n;
  }
  // A length byte, then `capacity` bytes: the text and zero padding. Readers accept lengths
  // 1..max_length.
  void String(std::string_view text, std::size_t capacity, std::size_t max_length,
              const char* what = "") {
    if (text.size() > max_length || text.size() > capacity) {
      Begin(0, what);
      Fail(StreamError::kOutOfRange);
      return;
    }
    Uint(static_cast<std::uint8_t>(text.size()), what);
    Bytes({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}, what);
    Zeros(capacity - text.size(), what);
  }
  // Range checks belong to readers: a writer is given values its own code made.
  void Check(bool /*valid*/, const char* /*what*/ = "") {}

  // Protobuf's base-128 varint.
  void Varint(std::uint64_t v) {
    while (v >= 0x80) {
      Uint(static_cast<std::uint8_t>(v | 0x80));
      v >>= 7;
    }
    Uint(static_cast<std::uint8_t>(v));
  }

 private:
  std::uint8_t* out_;
};

class ByteReader : public ByteStream {
 public:
  explicit ByteReader(std::span<const std::uint8_t> in) : ByteStream(in.size()), in_(in.data()) {}

  template <typename T>
  void Uint(T& value, const char* what = "") {
    static_assert(std::is_unsigned_v<T>, "fixed-layout integers are unsigned");
    if (!Begin(sizeof(T), what)) return;
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) v |= std::uint64_t{in_[pos_++]} << (8 * i);
    value = static_cast<T>(v);
  }
  template <typename E>
  void Enum(E& value, int first, int last, const char* what = "") {
    std::make_unsigned_t<std::underlying_type_t<E>> raw = 0;
    Uint(raw, what);
    if (!ok()) return;
    if (static_cast<int>(raw) < first || static_cast<int>(raw) > last) {
      Fail(StreamError::kOutOfRange);
      return;
    }
    value = static_cast<E>(raw);
  }
  void Bytes(std::span<std::uint8_t> out, const char* what = "") {
    if (!Begin(out.size(), what)) return;
    if (!out.empty()) std::memcpy(out.data(), in_ + pos_, out.size());
    pos_ += out.size();
  }
  void Constant(std::span<const std::uint8_t> expected, const char* what = "") {
    if (!Begin(expected.size(), what)) return;
    if (!expected.empty() && std::memcmp(in_ + pos_, expected.data(), expected.size()) != 0) {
      Fail(StreamError::kMismatch);
      return;
    }
    pos_ += expected.size();
  }
  // Padding: written as zeros, ignored on reading (PROTOCOL.md: "zero, ignored").
  void Zeros(std::size_t n, const char* what = "") {
    if (!Begin(n, what)) return;
    pos_ += n;
  }
  void String(std::string& text, std::size_t capacity, std::size_t max_length,
              const char* what = "") {
    std::uint8_t length = 0;
    Uint(length, what);
    if (!ok()) return;
    if (length == 0 || length > max_length || length > capacity) {
      Fail(StreamError::kOutOfRange);
      return;
    }
    if (!Begin(capacity, what)) return;
    text.assign(reinterpret_cast<const char*>(in_ + pos_), length);
    pos_ += capacity;
  }
  // Rejects the field just read (kOutOfRange at its offset) unless `valid`.
  void Check(bool valid, const char* what = "") {
    if (!ok() || valid) return;
    if (*what != '\0') field_ = what;
    Fail(StreamError::kOutOfRange);
  }
  // kTrailing unless every byte was read.
  void ExpectEnd() {
    if (!ok() || pos_ == capacity_) return;
    field_start_ = pos_;
    field_ = "end";
    Fail(StreamError::kTrailing);
  }

  // Protobuf primitives for the frame codec; each returns the stream's error after it.
  StreamError Varint(std::uint64_t* v) {
    *v = 0;
    for (int shift = 0; shift < 70; shift += 7) {
      std::uint8_t b = 0;
      Uint(b, "varint");
      if (!ok()) return error_;
      if (shift == 63 && b > 1) break;
      *v |= static_cast<std::uint64_t>(b & 0x7f) << shift;
      if (!(b & 0x80)) return StreamError::kNone;
    }
    Fail(StreamError::kBadVarint);
    return error_;
  }
  StreamError Fixed(int bytes, std::uint64_t* v) {
    *v = 0;
    if (!Begin(static_cast<std::size_t>(bytes), "fixed")) return error_;
    for (int i = 0; i < bytes; ++i) *v |= static_cast<std::uint64_t>(in_[pos_++]) << (8 * i);
    return StreamError::kNone;
  }
  // A varint length and that many bytes, as a view into the input.
  StreamError LengthDelimited(std::span<const std::uint8_t>* out) {
    std::uint64_t n = 0;
    if (Varint(&n) != StreamError::kNone) return error_;
    if (!Begin(0, "bytes")) return error_;
    if (n > capacity_ - pos_) {
      Fail(StreamError::kTruncated);
      return error_;
    }
    *out = std::span<const std::uint8_t>(in_ + pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::size_t>(n);
    return StreamError::kNone;
  }

  bool done() const { return pos_ == capacity_; }
  std::size_t remaining() const { return capacity_ - pos_; }

 private:
  const std::uint8_t* in_;
};

}  // namespace facecast
