#include "facecast/gltf/glb.h"

#include <cstdint>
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

void AppendU32(std::string* out, std::uint32_t v) {
  char c[4];
  std::memcpy(c, &v, 4);
  out->append(c, 4);
}

}  // namespace

Result<GlbChunks> SplitGlb(std::string_view bytes, std::string_view source) {
  const std::string where(source);
  if (bytes.size() < 20 || bytes.substr(0, 4) != "glTF")
    return Status::Error(where + ": not a GLB (no 'glTF' header)");
  if (ReadU32(bytes, 4) != 2)
    return Status::Error(where + ": GLB version " + std::to_string(ReadU32(bytes, 4)) +
                         ", expected 2");
  const std::size_t json_length = ReadU32(bytes, 12);
  if (ReadU32(bytes, 16) != kJsonChunk)
    return Status::Error(where + ": the GLB's first chunk is not JSON");
  if (20 + json_length > bytes.size())
    return Status::Error(where + ": the GLB's JSON chunk (" + std::to_string(json_length) +
                         " bytes) runs past the end of the file (" + std::to_string(bytes.size()) +
                         " bytes)");
  GlbChunks out;
  out.json = bytes.substr(20, json_length);
  const std::size_t at = 20 + json_length;
  if (at + 8 <= bytes.size()) {
    const std::size_t bin_length = ReadU32(bytes, at);
    if (ReadU32(bytes, at + 4) != kBinChunk)
      return Status::Error(where + ": the GLB's second chunk is not BIN");
    if (at + 8 + bin_length > bytes.size())
      return Status::Error(where + ": the GLB's BIN chunk (" + std::to_string(bin_length) +
                           " bytes) is truncated");
    out.bin = bytes.substr(at + 8, bin_length);
  }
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
