#include "facecast/gltf/glb.h"

#include <cstdint>
#include <cstdio>
#include <cstring>

namespace facecast::gltf {
namespace {

constexpr std::uint32_t kJsonChunk = 0x4E4F534Au;  // "JSON"
constexpr std::uint32_t kBinChunk = 0x004E4942u;   // "BIN\0"

std::uint32_t ReadU32(std::string_view bytes, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, bytes.data() + at, 4);
  return v;
}

// A chunk type as its four characters when they are printable ("JSON", "BIN"), else in hex.
std::string ChunkType(std::uint32_t type) {
  char c[4];
  std::memcpy(c, &type, 4);
  std::string text = "'";
  for (char ch : c) {
    if (ch == '\0') continue;
    if (ch < 0x20 || ch > 0x7e) {
      char hex[16];
      std::snprintf(hex, sizeof hex, "0x%08X", type);
      return hex;
    }
    text += ch;
  }
  return text + "'";
}

void AppendU32(std::string* out, std::uint32_t v) {
  char c[4];
  std::memcpy(c, &v, 4);
  out->append(c, 4);
}

}  // namespace

Result<GlbChunks> SplitGlb(std::string_view bytes, std::string_view source) {
  const std::string where(source);
  if (bytes.size() < 4 || bytes.substr(0, 4) != "glTF")
    return Status::Error(where + ": not a GLB (no 'glTF' header)");
  if (bytes.size() < 20)
    return Status::Error(where + ": GLB truncated: " + std::to_string(bytes.size()) +
                         " bytes, the header and the JSON chunk's header need 20");
  if (ReadU32(bytes, 4) != 2)
    return Status::Error(where + ": GLB version " + std::to_string(ReadU32(bytes, 4)) +
                         ", expected 2");
  if (const std::uint32_t length = ReadU32(bytes, 8); length != bytes.size()) {
    return Status::Error(where + ": GLB header says " + std::to_string(length) +
                         " bytes but the file has " + std::to_string(bytes.size()) +
                         " (truncated or padded)");
  }
  const std::size_t json_length = ReadU32(bytes, 12);
  if (const std::uint32_t type = ReadU32(bytes, 16); type != kJsonChunk)
    return Status::Error(where + ": the GLB's first chunk is of type " + ChunkType(type) +
                         ", expected JSON");
  if (20 + json_length > bytes.size())
    return Status::Error(where + ": the GLB's JSON chunk (" + std::to_string(json_length) +
                         " bytes) runs past the end of the file (" + std::to_string(bytes.size()) +
                         " bytes)");
  GlbChunks out;
  out.json = bytes.substr(20, json_length);
  const std::size_t at = 20 + json_length;
  if (at == bytes.size()) return out;
  if (at + 8 > bytes.size())
    return Status::Error(where + ": " + std::to_string(bytes.size() - at) +
                         " bytes after the GLB's JSON chunk, too few for a chunk header (8)");
  const std::size_t bin_length = ReadU32(bytes, at);
  if (const std::uint32_t type = ReadU32(bytes, at + 4); type != kBinChunk)
    return Status::Error(where + ": the GLB's second chunk is of type " + ChunkType(type) +
                         ", expected BIN");
  if (at + 8 + bin_length > bytes.size())
    return Status::Error(where + ": the GLB's BIN chunk (" + std::to_string(bin_length) +
                         " bytes) is truncated");
  out.bin = bytes.substr(at + 8, bin_length);
  return out;
}

std::string PackGlb(std::string_view json, std::string_view bin) {
  const std::size_t json_padded = (json.size() + 3) / 4 * 4;
  const std::size_t bin_padded = (bin.size() + 3) / 4 * 4;
  std::string out;
  out.reserve(12 + 8 + json_padded + 8 + bin_padded);
  out += "glTF";
  AppendU32(&out, 2);
  AppendU32(&out, static_cast<std::uint32_t>(12 + 8 + json_padded + 8 + bin_padded));
  AppendU32(&out, static_cast<std::uint32_t>(json_padded));
  AppendU32(&out, kJsonChunk);
  out += json;
  out.append(json_padded - json.size(), ' ');
  AppendU32(&out, static_cast<std::uint32_t>(bin_padded));
  AppendU32(&out, kBinChunk);
  out += bin;
  out.append(bin_padded - bin.size(), '\0');
  return out;
}

}  // namespace facecast::gltf
