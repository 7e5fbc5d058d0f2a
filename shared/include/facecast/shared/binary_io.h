// The framing every Facecast binary file shares (.fcface face models, FACE.model personal faces,
// .sdm lip regressors): an 8-byte magic, a u32 version, a body of little-endian fields without
// padding, and a u32 FNV-1a (32-bit) of every preceding byte. Each format's field list lives with
// its own code (capture/face/README.md); this header only frames, writes and reads fields.
//
//   BinaryWriter w(kFormat);           // magic + version
//   w.Pod<std::uint32_t>(count);  w.PodArray(floats.data(), floats.size());
//   WriteFileAtomically(path, std::move(w).Finish());   // + checksum (facecast/shared/files.h)
//
//   Result<BinaryReader> r = OpenBinary(bytes, kFormat, path.string());  // magic, version,
//   checksum FACECAST_RETURN_IF_ERROR(r->Pod(&count, "vertex count"));  ...  r->ExpectEnd();
//
// Byte order: every field is little-endian on disk whatever the host; floats are IEEE-754 bit
// patterns. Errors are Status values (the bytes come from the world), each message starting with
// the source the reader was given and the byte offset in the file, e.g.
//   "face.fcface: byte 12: truncated reading 'vertex count' (needs 4 bytes, 2 left)"
//   "face.fcface: byte 0: not a .fcface file (bad magic)"
//   "face.fcface: byte 8: version 3, this build reads 1"
//   "face.fcface: byte 1020: checksum mismatch (corrupt or truncated file)"
// A reader never reads outside the view it was given and never allocates for the caller.
// Thread-safety: no shared state; one writer or reader per thread (they are cheap, movable values).
// The bytes a BinaryReader views must outlive it.
#pragma once

#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>

#include "facecast/shared/little_endian.h"
#include "facecast/shared/status.h"

namespace facecast {

// FNV-1a, 32-bit (offset basis 2166136261, prime 16777619) over `bytes`.
std::uint32_t Fnv1a32(std::string_view bytes);

// What identifies one file format.
struct BinaryFormat {
  std::string_view magic;  // Exactly 8 bytes (may contain '\0').
  std::uint32_t version = 0;
  std::string_view name;  // For messages: "not a <name> file (bad magic)".
};

namespace binary_io_internal {
template <typename T>
constexpr bool kIsField = std::is_arithmetic_v<T> && !std::is_same_v<T, bool>;

template <typename T>
void StoreLittle(T value, char* out) {
  StoreLittleEndian(value, out);
}
template <typename T>
T LoadLittle(const char* in) {
  return LoadLittleEndian<T>(in);
}
}  // namespace binary_io_internal

// Appends fields to a growing byte string that starts with the format's magic and version.
class BinaryWriter {
 public:
  explicit BinaryWriter(const BinaryFormat& format);

  // One integer or float, little-endian.
  template <typename T>
  void Pod(T value) {
    static_assert(binary_io_internal::kIsField<T>, "fields are integers or floats of fixed width");
    char bytes[sizeof(T)];
    binary_io_internal::StoreLittle(value, bytes);
    out_.append(bytes, sizeof bytes);
  }
  // `count` consecutive values, each little-endian.
  template <typename T>
  void PodArray(const T* values, std::size_t count) {
    static_assert(binary_io_internal::kIsField<T>, "fields are integers or floats of fixed width");
    if constexpr (std::endian::native == std::endian::little) {
      out_.append(reinterpret_cast<const char*>(values), count * sizeof(T));
    } else {
      for (std::size_t i = 0; i < count; ++i) Pod(values[i]);
    }
  }
  // Raw bytes as they are (names, an embedded file).
  void Bytes(std::string_view bytes) { out_.append(bytes); }

  // Bytes written so far (magic and version included).
  std::size_t size() const { return out_.size(); }

  // Appends the FNV-1a of everything written and hands the file's bytes over.
  std::string Finish() &&;

 private:
  std::string out_;
};

// Reads fields from a view, front to back; every read is bounds-checked and a short read is a
// Status naming `what` was being read. Offsets in messages count from the start of the file.
class BinaryReader {
 public:
  // Reads `body` (no framing checks; prefer OpenBinary). `first_offset` is the file offset of
  // body[0].
  BinaryReader(std::string_view body, std::string source, std::size_t first_offset = 0);

  template <typename T>
  Status Pod(T* value, std::string_view what) {
    static_assert(binary_io_internal::kIsField<T>, "fields are integers or floats of fixed width");
    if (remaining() < sizeof(T)) return Truncated(sizeof(T), what);
    *value = binary_io_internal::LoadLittle<T>(body_.data() + pos_);
    pos_ += sizeof(T);
    return Status::Ok();
  }
  // `count` consecutive values into values[0, count); nothing is written when they are not all
  // there.
  template <typename T>
  Status PodArray(T* values, std::size_t count, std::string_view what) {
    static_assert(binary_io_internal::kIsField<T>, "fields are integers or floats of fixed width");
    if (remaining() / sizeof(T) < count) {
      constexpr std::size_t kMaxCount = static_cast<std::size_t>(-1) / sizeof(T);
      return Truncated(count > kMaxCount ? static_cast<std::size_t>(-1) : count * sizeof(T), what);
    }
    for (std::size_t i = 0; i < count; ++i) {
      values[i] = binary_io_internal::LoadLittle<T>(body_.data() + pos_);
      pos_ += sizeof(T);
    }
    return Status::Ok();
  }
  // The next `size` bytes as a view into the reader's bytes.
  Status View(std::size_t size, std::string_view* bytes, std::string_view what);

  // Ok when every byte of the body was read; otherwise names the trailing bytes.
  Status ExpectEnd() const;

  // "<source>: byte <offset>: <what>" at the current offset, for the caller's own checks.
  Status Error(std::string_view what) const;

  std::size_t remaining() const { return body_.size() - pos_; }
  std::size_t offset() const { return first_offset_ + pos_; }  // In the file.
  const std::string& source() const { return source_; }

 private:
  Status Truncated(std::size_t need, std::string_view what) const;

  std::string_view body_;
  std::string source_;
  std::size_t first_offset_ = 0;
  std::size_t pos_ = 0;
};

// Checks, in this order, the magic, the version and the trailing checksum of `file`, and returns a
// reader over the body between the version and the checksum. `source` (usually the path) starts
// every message. `file` must outlive the reader.
Result<BinaryReader> OpenBinary(std::string_view file, const BinaryFormat& format,
                                std::string source);

}  // namespace facecast
