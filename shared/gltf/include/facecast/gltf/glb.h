#pragma once
// The GLB container of glTF 2.0 (the spec's "Binary glTF Layout"): a 12-byte header ("glTF",
// version 2, total length), a JSON chunk padded with spaces to 4 bytes, and an optional BIN chunk
// padded with zeros; all lengths little-endian uint32. One writer and one splitter for the avatar
// reader and for the tools and tests that edit a GLB's JSON (the VRM exporter, compressed copies,
// test builders).

#include <string>
#include <string_view>

#include "facecast/shared/status.h"

namespace facecast::gltf {

struct GlbChunks {
  std::string_view json;
  std::string_view bin;  // Empty when the file has no BIN chunk.
};

// Views into `bytes` (which must outlive them). Refuses, saying what it found and what was expected
// (prefixed by `source`): no "glTF" magic, fewer than 20 bytes, a version other than 2, a header
// length other than the file's, a first chunk not JSON or longer than the file, a second chunk not
// BIN or cut short. Chunks after the BIN chunk are ignored, as the spec asks.
Result<GlbChunks> SplitGlb(std::string_view bytes, std::string_view source);

// A GLB of the JSON text and the binary buffer, each padded as the spec asks.
std::string PackGlb(std::string_view json, std::string_view bin);

}  // namespace facecast::gltf
