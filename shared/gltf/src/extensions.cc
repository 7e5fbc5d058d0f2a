#include "extensions.h"

#include <draco/compression/decode.h>
#include <meshoptimizer.h>
#include <webp/decode.h>

#include <algorithm>
#include <cstring>

#include "facecast/shared/files.h"

namespace facecast::gltf::detail {
namespace {

Result<std::string> DecodeBase64(std::string_view text, const std::string& where) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::string out;
  out.reserve(text.size() / 4 * 3);
  std::uint32_t bits = 0;
  int count = 0;
  for (char c : text) {
    if (c == '=') break;
    const int v = value(c);
    if (v < 0) return Status::Error(where + ": invalid base64 character in a data URI");
    bits = (bits << 6) | static_cast<std::uint32_t>(v);
    if (++count == 4) {
      out.push_back(static_cast<char>(bits >> 16));
      out.push_back(static_cast<char>(bits >> 8));
      out.push_back(static_cast<char>(bits));
      bits = 0;
      count = 0;
    }
  }
  if (count == 2) out.push_back(static_cast<char>(bits >> 4));
  if (count == 3) {
    out.push_back(static_cast<char>(bits >> 10));
    out.push_back(static_cast<char>(bits >> 2));
  }
  return out;
}

// The bytes of buffer `index`: the GLB's BIN chunk, a data URI or a file beside the glTF.
Result<std::string> BufferBytes(const nlohmann::json& json, std::size_t index, std::string_view bin,
                                const std::filesystem::path& base_dir, const std::string& source) {
  const nlohmann::json& buffer = json["buffers"][index];
  const std::string where = source + ": buffer " + std::to_string(index);
  if (!buffer.contains("uri")) {
    if (bin.empty()) return Status::Error(where + " has no uri and the file has no BIN chunk");
    return std::string(bin);
  }
  const std::string uri = buffer["uri"].is_string() ? buffer["uri"].get<std::string>() : "";
  if (uri.rfind("data:", 0) == 0) {
    const std::size_t comma = uri.find(";base64,");
    if (comma == std::string::npos) return Status::Error(where + ": data URI is not base64");
    return DecodeBase64(std::string_view(uri).substr(comma + 8), where);
  }
  Result<std::string> bytes = ReadFile(base_dir / uri);
  if (!bytes.ok()) return Status::Error(where + ": " + bytes.message());
  return bytes;
}

void Pad(std::string* bytes, char with) {
  while (bytes->size() % 4 != 0) bytes->push_back(with);
}

}  // namespace

Result<std::optional<std::string>> DecodeMeshoptViews(nlohmann::json* json, std::string_view bin,
                                                      const std::filesystem::path& base_dir,
                                                      const std::string& source,
                                                      int* decoded_views) {
  *decoded_views = 0;
  if (!json->contains("bufferViews") || !(*json)["bufferViews"].is_array())
    return std::optional<std::string>();
  nlohmann::json& views = (*json)["bufferViews"];
  if (!json->contains("buffers") || !(*json)["buffers"].is_array())
    (*json)["buffers"] = nlohmann::json::array();
  nlohmann::json& buffers = (*json)["buffers"];
  // The buffer the new binary chunk becomes: the GLB's own (uri-less) buffer, grown, or a new one.
  int bin_buffer = -1;
  for (std::size_t b = 0; b < buffers.size(); ++b) {
    if (!buffers[b].contains("uri") && !bin.empty()) {
      bin_buffer = static_cast<int>(b);
      break;
    }
  }
  std::string chunk(bin);
  std::vector<std::string> cache(buffers.size());
  std::vector<bool> loaded(buffers.size(), false);
  for (std::size_t v = 0; v < views.size(); ++v) {
    nlohmann::json& view = views[v];
    if (!view.contains("extensions") || !view["extensions"].contains("EXT_meshopt_compression"))
      continue;
    const nlohmann::json& ext = view["extensions"]["EXT_meshopt_compression"];
    const std::string where =
        source + ": bufferView " + std::to_string(v) + " EXT_meshopt_compression";
    if (!ext.is_object() || !ext.contains("buffer") || !ext["buffer"].is_number_unsigned() ||
        !ext.contains("byteLength") || !ext.contains("byteStride") || !ext.contains("count") ||
        !ext.contains("mode")) {
      return Status::Error(where + ": expected buffer, byteLength, byteStride, count and mode");
    }
    const auto buffer = ext["buffer"].get<std::size_t>();
    if (buffer >= buffers.size())
      return Status::Error(where + ": buffer " + std::to_string(buffer) + " does not exist");
    if (!loaded[buffer]) {
      Result<std::string> bytes = BufferBytes(*json, buffer, bin, base_dir, source);
      if (!bytes.ok()) return bytes.status();
      cache[buffer] = std::move(*bytes);
      loaded[buffer] = true;
    }
    const std::string& data = cache[buffer];
    const auto offset = ext.value("byteOffset", std::size_t{0});
    const auto length = ext["byteLength"].get<std::size_t>();
    const auto stride = ext["byteStride"].get<std::size_t>();
    const auto count = ext["count"].get<std::size_t>();
    const std::string mode = ext["mode"].is_string() ? ext["mode"].get<std::string>() : "";
    const std::string filter = ext.value("filter", std::string("NONE"));
    if (offset > data.size() || length > data.size() - offset)
      return Status::Error(where + ": bytes " + std::to_string(offset) + "+" +
                           std::to_string(length) + " run past buffer " + std::to_string(buffer) +
                           " (" + std::to_string(data.size()) + " bytes)");
    if (stride == 0 || stride > 256 || count > (std::size_t{1} << 26))
      return Status::Error(where + ": implausible byteStride " + std::to_string(stride) +
                           " or count " + std::to_string(count));
    std::string decoded(count * stride, '\0');
    const auto* in = reinterpret_cast<const unsigned char*>(data.data() + offset);
    int rc = -1;
    if (mode == "ATTRIBUTES") {
      if (stride % 4 != 0)
        return Status::Error(where + ": ATTRIBUTES byteStride must be a multiple of 4");
      rc = meshopt_decodeVertexBuffer(decoded.data(), count, stride, in, length);
    } else if (mode == "TRIANGLES" || mode == "INDICES") {
      if (stride != 2 && stride != 4)
        return Status::Error(where + ": " + mode + " byteStride must be 2 or 4");
      // (libmeshoptimizer asserts these rather than returning an error.)
      if (mode == "TRIANGLES" && count % 3 != 0)
        return Status::Error(where + ": TRIANGLES count " + std::to_string(count) +
                             " is not a multiple of 3");
      rc = mode == "TRIANGLES"
               ? meshopt_decodeIndexBuffer(decoded.data(), count, stride, in, length)
               : meshopt_decodeIndexSequence(decoded.data(), count, stride, in, length);
    } else {
      return Status::Error(where + ": unknown mode '" + mode +
                           "' (expected ATTRIBUTES, TRIANGLES or INDICES)");
    }
    if (rc != 0)
      return Status::Error(where + ": meshopt could not decode the data (error " +
                           std::to_string(rc) + "): corrupt or truncated");
    if (filter == "OCTAHEDRAL") {
      if (stride != 4 && stride != 8) return Status::Error(where + ": OCTAHEDRAL needs stride 4/8");
      meshopt_decodeFilterOct(decoded.data(), count, stride);
    } else if (filter == "QUATERNION") {
      if (stride != 8) return Status::Error(where + ": QUATERNION needs byteStride 8");
      meshopt_decodeFilterQuat(decoded.data(), count, stride);
    } else if (filter == "EXPONENTIAL") {
      if (stride % 4 != 0) return Status::Error(where + ": EXPONENTIAL needs a stride of 4k");
      meshopt_decodeFilterExp(decoded.data(), count, stride);
    } else if (filter != "NONE") {
      return Status::Error(where + ": unknown filter '" + filter + "'");
    }
    Pad(&chunk, '\0');
    view["byteOffset"] = chunk.size();
    view["byteLength"] = decoded.size();
    view["buffer"] = -1;  // Set below, once the chunk's buffer index is known.
    if (mode == "ATTRIBUTES") view["byteStride"] = stride;
    chunk += decoded;
    view["extensions"].erase("EXT_meshopt_compression");
    if (view["extensions"].empty()) view.erase("extensions");
    ++*decoded_views;
  }
  if (*decoded_views == 0) return std::optional<std::string>();
  // Fallback buffers carry no data (that is what the extension saves); no view points there now.
  for (nlohmann::json& buffer : buffers) {
    if (buffer.contains("extensions") && buffer["extensions"].contains("EXT_meshopt_compression")) {
      buffer = {{"byteLength", 1}, {"uri", "data:application/octet-stream;base64,AA=="}};
    }
  }
  if (bin_buffer < 0) {
    buffers.push_back(nlohmann::json::object());
    bin_buffer = static_cast<int>(buffers.size() - 1);
  }
  Pad(&chunk, '\0');
  buffers[static_cast<std::size_t>(bin_buffer)]["byteLength"] = chunk.size();
  for (nlohmann::json& view : views) {
    if (view.value("buffer", 0) == -1) view["buffer"] = bin_buffer;
  }
  return std::optional<std::string>(std::move(chunk));
}

bool PointDracoIndicesAtTheirPayload(nlohmann::json* json) {
  bool changed = false;
  if (!json->contains("meshes") || !(*json)["meshes"].is_array() || !json->contains("accessors"))
    return false;
  nlohmann::json& accessors = (*json)["accessors"];
  for (const nlohmann::json& mesh : (*json)["meshes"]) {
    if (!mesh.is_object() || !mesh.contains("primitives") || !mesh["primitives"].is_array())
      continue;
    for (const nlohmann::json& primitive : mesh["primitives"]) {
      if (!primitive.is_object() || !primitive.contains("extensions") ||
          !primitive["extensions"].contains("KHR_draco_mesh_compression") ||
          !primitive.contains("indices") || !primitive["indices"].is_number_unsigned())
        continue;
      const nlohmann::json& draco = primitive["extensions"]["KHR_draco_mesh_compression"];
      const auto index = primitive["indices"].get<std::size_t>();
      if (index >= accessors.size() || !accessors[index].is_object() ||
          accessors[index].contains("bufferView") || !draco.contains("bufferView"))
        continue;
      accessors[index]["bufferView"] = draco["bufferView"];
      changed = true;
    }
  }
  return changed;
}

Result<DracoPrimitive> DecodeDracoPrimitive(const tinygltf::Model& model,
                                            const tinygltf::Primitive& primitive,
                                            std::string_view compressed, const std::string& where) {
  const tinygltf::Value& ext = primitive.extensions.at("KHR_draco_mesh_compression");
  const std::string what = where + " KHR_draco_mesh_compression";
  if (!ext.IsObject() || !ext.Has("attributes") || !ext.Get("attributes").IsObject())
    return Status::Error(what + ": expected bufferView and attributes");
  draco::DecoderBuffer buffer;
  buffer.Init(compressed.data(), compressed.size());
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
  if (!decoded.ok())
    return Status::Error(
        what + ": Draco could not decode the mesh: " + decoded.status().error_msg_string());
  const std::unique_ptr<draco::Mesh> mesh = std::move(decoded).value();
  DracoPrimitive out;
  const std::size_t points = mesh->num_points();
  const tinygltf::Value& attributes = ext.Get("attributes");
  for (const std::string& name : attributes.Keys()) {
    auto it = primitive.attributes.find(name);
    if (it == primitive.attributes.end()) continue;  // Only attributes the primitive names count.
    const int accessor = it->second;
    if (accessor < 0 || accessor >= static_cast<int>(model.accessors.size()))
      return Status::Error(what + ": " + name + " accessor does not exist");
    const draco::PointAttribute* attribute = mesh->GetAttributeByUniqueId(
        static_cast<std::uint32_t>(attributes.Get(name).GetNumberAsInt()));
    if (attribute == nullptr)
      return Status::Error(what + ": " + name + ": the Draco mesh has no attribute " +
                           std::to_string(attributes.Get(name).GetNumberAsInt()));
    const int components = tinygltf::GetNumComponentsInType(
        static_cast<std::uint32_t>(model.accessors[static_cast<std::size_t>(accessor)].type));
    if (components <= 0 || components > 4 || attribute->num_components() != components)
      return Status::Error(
          what + ": " + name + " has " + std::to_string(attribute->num_components()) +
          " components in the Draco data, the accessor wants " + std::to_string(components));
    std::vector<float> values(points * static_cast<std::size_t>(components));
    for (std::size_t p = 0; p < points; ++p) {
      attribute->ConvertValue<float>(
          attribute->mapped_index(draco::PointIndex(static_cast<std::uint32_t>(p))),
          static_cast<std::int8_t>(components), &values[p * static_cast<std::size_t>(components)]);
    }
    out.attributes.emplace_back(accessor, std::move(values));
  }
  out.indices.reserve(static_cast<std::size_t>(mesh->num_faces()) * 3);
  for (draco::FaceIndex f(0); f < mesh->num_faces(); ++f) {
    const draco::Mesh::Face& face = mesh->face(f);
    for (int k = 0; k < 3; ++k) out.indices.push_back(face[k].value());
  }
  out.indices_accessor = primitive.indices;
  return out;
}

bool LoadImage(tinygltf::Image* image, int index, std::string* error, std::string* warning,
               int width, int height, const unsigned char* bytes, int size, void* user) {
  auto* log = static_cast<ImageLoadLog*>(user);
  const std::string_view data(reinterpret_cast<const char*>(bytes), static_cast<std::size_t>(size));
  static constexpr unsigned char kKtx2[] = {0xAB, 'K', 'T', 'X', ' ', '2', '0', 0xBB};
  if (data.size() >= 8 && std::memcmp(data.data(), kKtx2, 8) == 0) {
    log->ktx2_images.push_back(index);
    return true;  // No Debian decoder for Basis Universal: the material falls back (see report).
  }
  if (!log->decode) return true;
  if (data.size() >= 12 && data.substr(0, 4) == "RIFF" && data.substr(8, 4) == "WEBP") {
    int w = 0, h = 0;
    std::uint8_t* rgba = WebPDecodeRGBA(bytes, static_cast<std::size_t>(size), &w, &h);
    if (rgba == nullptr) {
      *error += "image " + std::to_string(index) + ": libwebp could not decode the WebP data\n";
      return false;
    }
    image->width = w;
    image->height = h;
    image->component = 4;
    image->bits = 8;
    image->pixel_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
    image->image.assign(rgba, rgba + static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4);
    WebPFree(rgba);
    ++log->webp_images;
    return true;
  }
  // No option pointer: tinygltf's defaults (4 channels, as SetPreserveImageChannels(false) asks).
  return tinygltf::LoadImageData(image, index, error, warning, width, height, bytes, size, nullptr);
}

}  // namespace facecast::gltf::detail
