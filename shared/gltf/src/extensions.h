// The glTF extensions that need a decoder before (or while) the core reader runs: meshopt buffer
// views (libmeshoptimizer), Draco primitives (libdraco) and WebP/KTX2 images (libwebp; KTX2 is only
// recognised). Private to facecast::gltf.
#pragma once

#include <tiny_gltf.h>

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/shared/status.h"

namespace facecast::gltf::detail {

// EXT_meshopt_compression: every compressed bufferView is decoded (meshopt_decodeVertexBuffer /
// IndexBuffer / IndexSequence, then the OCTAHEDRAL, QUATERNION or EXPONENTIAL filter) into one new
// binary chunk, the views are pointed at it, and the fallback buffers (which hold no data) are
// replaced by one-byte stubs, so tinygltf reads a core glTF. Returns the new BIN chunk (`bin`, the
// GLB's own, followed by the decoded views; the JSON names it as a uri-less buffer), or nullopt
// when no view is compressed.
Result<std::optional<std::string>> DecodeMeshoptViews(nlohmann::json* json, std::string_view bin,
                                                      const std::filesystem::path& base_dir,
                                                      const std::string& source,
                                                      int* decoded_views);

// tinygltf 2.7 refuses an index accessor without a bufferView, which is how Draco primitives store
// theirs: point it at the Draco payload's view (the reader takes the decoded indices instead).
// Returns whether the JSON changed.
bool PointDracoIndicesAtTheirPayload(nlohmann::json* json);

// KHR_draco_mesh_compression on one primitive: the decoded attributes (by the glTF accessor each
// one fills, flat floats) and the triangle indices.
struct DracoPrimitive {
  std::vector<std::pair<int, std::vector<float>>> attributes;  // (accessor, values)
  std::vector<std::uint32_t> indices;
  int indices_accessor = -1;
};
Result<DracoPrimitive> DecodeDracoPrimitive(const tinygltf::Model& model,
                                            const tinygltf::Primitive& primitive,
                                            std::string_view compressed, const std::string& where);

// What the image loader saw, for the load report.
struct ImageLoadLog {
  std::vector<int> ktx2_images;  // Images we cannot decode (KHR_texture_basisu).
  int webp_images = 0;
  bool decode = true;
};
// tinygltf's image callback: WebP through libwebp, KTX2 recognised and left empty (logged),
// anything else through tinygltf's own stb_image (PNG, JPEG). `user` is an ImageLoadLog.
bool LoadImage(tinygltf::Image* image, int index, std::string* error, std::string* warning,
               int width, int height, const unsigned char* bytes, int size, void* user);

}  // namespace facecast::gltf::detail
