#include "facecast/shared/binary_io.h"

#include <utility>

namespace facecast {
namespace {

constexpr std::size_t kMagicSize = 8;
constexpr std::size_t kVersionSize = 4;
constexpr std::size_t kChecksumSize = 4;

}  // namespace

std::uint32_t Fnv1a32(std::string_view bytes) {
  std::uint32_t h = 2166136261u;
  for (char c : bytes) {
    h ^= static_cast<std::uint8_t>(c);
    h *= 16777619u;
  }
  return h;
}

BinaryWriter::BinaryWriter(const BinaryFormat& format) {
  FACECAST_CHECK(format.magic.size() == kMagicSize);
  out_.append(format.magic);
  Pod<std::uint32_t>(format.version);
}

std::string BinaryWriter::Finish() && {
  Pod<std::uint32_t>(Fnv1a32(out_));
  return std::move(out_);
}

BinaryReader::BinaryReader(std::string_view body, std::string source, std::size_t first_offset)
    : body_(body), source_(std::move(source)), first_offset_(first_offset) {}

Status BinaryReader::View(std::size_t size, std::string_view* bytes, std::string_view what) {
  if (remaining() < size) return Truncated(size, what);
  *bytes = body_.substr(pos_, size);
  pos_ += size;
  return Status::Ok();
}

Status BinaryReader::ExpectEnd() const {
  if (remaining() == 0) return Status::Ok();
  return Error(std::to_string(remaining()) + " trailing bytes after the last field");
}

Status BinaryReader::Error(std::string_view what) const {
  return Status::Error(source_ + ": byte " + std::to_string(offset()) + ": " + std::string(what));
}

Status BinaryReader::Truncated(std::size_t need, std::string_view what) const {
  return Error("truncated reading '" + std::string(what) + "' (needs " + std::to_string(need) +
               " bytes, " + std::to_string(remaining()) + " left)");
}

Result<BinaryReader> OpenBinary(std::string_view file, const BinaryFormat& format,
                                std::string source) {
  FACECAST_CHECK(format.magic.size() == kMagicSize);
  auto at = [&](std::size_t offset, const std::string& what) {
    return Status::Error(source + ": byte " + std::to_string(offset) + ": " + what);
  };
  if (file.substr(0, kMagicSize) != format.magic.substr(0, file.size())) {
    return at(0, "not a " + std::string(format.name) + " file (bad magic)");
  }
  BinaryReader header(file, source);
  std::string_view magic;
  std::uint32_t version = 0, stored = 0;
  FACECAST_RETURN_IF_ERROR(header.View(kMagicSize, &magic, "magic"));
  FACECAST_RETURN_IF_ERROR(header.Pod(&version, "version"));
  if (version != format.version) {
    return at(kMagicSize, "version " + std::to_string(version) + ", this build reads " +
                              std::to_string(format.version));
  }
  FACECAST_RETURN_IF_ERROR(header.Pod(&stored, "checksum"));  // At least room for one.
  const std::size_t body_end = file.size() - kChecksumSize;
  stored = binary_io_internal::LoadLittle<std::uint32_t>(file.data() + body_end);
  if (stored != Fnv1a32(file.substr(0, body_end)))
    return at(body_end, "checksum mismatch (corrupt or truncated file)");
  constexpr std::size_t kBodyStart = kMagicSize + kVersionSize;
  return BinaryReader(file.substr(kBodyStart, body_end - kBodyStart), std::move(source),
                      kBodyStart);
}

}  // namespace facecast
