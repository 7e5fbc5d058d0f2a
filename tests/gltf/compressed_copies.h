// Compressed copies of a core glTF avatar (our own GLBs: the face is the first mesh's first
// primitive, its node the first node; other meshes and the skin are compressed as they are), made
// with the libraries' own encoders because Debian 12 packages no gltfpack (it is only on npm):
// meshopt_encode*Buffer with KHR_mesh_quantization laid out as gltfpack does it, and Draco's
// encoder. Shared by the reader tests (tests/gltf) and the render comparison (tests/viewer).
// Header-only test support.
#pragma once

#include <draco/compression/encode.h>
#include <draco/mesh/mesh.h>
#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/gltf/glb.h"

namespace facecast::gltf::testing {

struct Glb {
  nlohmann::json json;
  std::string bin;

  static Glb Parse(const std::string& bytes) {
    Result<GlbChunks> chunks = SplitGlb(bytes, "test GLB");
    if (!chunks.ok()) throw std::runtime_error(chunks.message());
    Glb glb;
    glb.json = nlohmann::json::parse(chunks->json);
    glb.bin = std::string(chunks->bin);
    return glb;
  }

  std::string Bytes() const { return PackGlb(json.dump(), bin); }

  // The raw bytes of a tightly packed accessor (every accessor of our avatars is).
  std::string AccessorBytes(int accessor, std::size_t element) const {
    const auto& a = json["accessors"][accessor];
    const auto& v = json["bufferViews"][a["bufferView"].get<int>()];
    const std::size_t start =
        v.value("byteOffset", std::size_t{0}) + a.value("byteOffset", std::size_t{0});
    return bin.substr(start, a["count"].get<std::size_t>() * element);
  }
  std::vector<float> Floats(int accessor, int components) const {
    const std::string raw = AccessorBytes(accessor, static_cast<std::size_t>(components) * 4);
    std::vector<float> out(raw.size() / 4);
    std::memcpy(out.data(), raw.data(), raw.size());
    return out;
  }
  std::vector<std::uint32_t> Indices(int accessor) const {
    const std::string raw = AccessorBytes(accessor, 4);
    std::vector<std::uint32_t> out(raw.size() / 4);
    std::memcpy(out.data(), raw.data(), raw.size());
    return out;
  }
  // Every sparse accessor without a bufferView (our avatars' morph targets) made dense in the BIN
  // chunk, so that each accessor is one tightly packed view the copies can re-encode.
  void Densify() {
    for (auto& a : json["accessors"]) {
      if (!a.contains("sparse") || a.contains("bufferView")) continue;
      const std::size_t element = ElementSizeOf(a);
      const std::size_t count = a["count"];
      std::string dense(count * element, '\0');
      const auto& sparse = a["sparse"];
      const std::size_t k = sparse["count"];
      const auto view_start = [&](const nlohmann::json& ref) {
        const auto& v = json["bufferViews"][ref["bufferView"].get<int>()];
        return v.value("byteOffset", std::size_t{0}) + ref.value("byteOffset", std::size_t{0});
      };
      const std::size_t indices = view_start(sparse["indices"]);
      const std::size_t values = view_start(sparse["values"]);
      const int index_type = sparse["indices"]["componentType"];
      for (std::size_t i = 0; i < k; ++i) {
        std::uint32_t target = 0;
        if (index_type == 5121) {
          target = static_cast<unsigned char>(bin[indices + i]);
        } else if (index_type == 5123) {
          std::uint16_t t16 = 0;
          std::memcpy(&t16, bin.data() + indices + 2 * i, 2);
          target = t16;
        } else {
          std::memcpy(&target, bin.data() + indices + 4 * i, 4);
        }
        std::memcpy(dense.data() + target * element, bin.data() + values + i * element, element);
      }
      a.erase("sparse");
      a["bufferView"] = AddView(dense, &bin, 0);
    }
    json["buffers"][0]["byteLength"] = bin.size();
  }
  static std::size_t ElementSizeOf(const nlohmann::json& a) {
    const std::string type = a["type"];
    const std::size_t components = type == "SCALAR" ? 1
                                   : type == "VEC2" ? 2
                                   : type == "VEC3" ? 3
                                   : type == "VEC4" ? 4
                                   : type == "MAT4" ? 16
                                                    : 9;
    const int kind = a["componentType"];
    const std::size_t size = kind == 5120 || kind == 5121   ? 1
                             : kind == 5122 || kind == 5123 ? 2
                                                            : 4;
    return components * size;
  }
  // Bytes per element of an accessor (tightly packed).
  std::size_t ElementSize(int accessor) const { return ElementSizeOf(json["accessors"][accessor]); }
  // Whether an accessor belongs to the first primitive of the first mesh (attributes, indices,
  // targets): the one the copies compress and quantise.
  bool OfFirstPrimitive(int accessor) const {
    const auto& primitive = json["meshes"][0]["primitives"][0];
    for (const auto& [name, index] : primitive["attributes"].items()) {
      if (index.get<int>() == accessor) return true;
    }
    if (primitive["indices"].get<int>() == accessor) return true;
    for (const auto& target : primitive.value("targets", nlohmann::json::array())) {
      for (const auto& [name, index] : target.items()) {
        if (index.get<int>() == accessor) return true;
      }
    }
    return false;
  }
  int AddView(const std::string& bytes, std::string* into, int buffer) {
    while (into->size() % 4 != 0) into->push_back('\0');
    nlohmann::json view = {
        {"buffer", buffer}, {"byteOffset", into->size()}, {"byteLength", bytes.size()}};
    *into += bytes;
    json["bufferViews"].push_back(view);
    return static_cast<int>(json["bufferViews"].size() - 1);
  }
  void Uses(const std::string& extension, bool required) {
    json["extensionsUsed"].push_back(extension);
    if (required) json["extensionsRequired"].push_back(extension);
  }
};

template <typename T>
std::string BytesOf(const std::vector<T>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

// gltfpack's layout: positions as 14-bit unsigned shorts (padded to 8 bytes) that a new child
// node's translation and scale put back, normals as 8-bit octahedral (OCTAHEDRAL filter), morph
// deltas in the quantised frame as floats through the EXPONENTIAL filter, and every vertex stream
// and the indices meshopt-compressed. The original data move to a fallback buffer that holds
// nothing.
inline std::string MeshoptCopy(const std::string& glb_bytes) {
  Glb in = Glb::Parse(glb_bytes);
  in.Densify();
  Glb out = in;
  nlohmann::json& j = out.json;
  std::string compressed;
  j["bufferViews"] = nlohmann::json::array();
  j["buffers"] = nlohmann::json::array();
  j["buffers"].push_back(nlohmann::json::object());
  j["buffers"].push_back(nlohmann::json::object());
  // Buffer 0 holds the compressed streams (BIN chunk); buffer 1 is the fallback nobody reads.
  std::size_t fallback_length = 0;
  auto add_compressed = [&](const std::string& encoded, std::size_t stride, std::size_t count,
                            const char* mode, const char* filter) {
    const std::size_t view_length = stride * count;
    nlohmann::json view = {
        {"buffer", 1}, {"byteOffset", fallback_length}, {"byteLength", view_length}};
    if (std::string(mode) == "ATTRIBUTES") view["byteStride"] = stride;
    while (compressed.size() % 4 != 0) compressed.push_back('\0');
    view["extensions"]["EXT_meshopt_compression"] = {{"buffer", 0},
                                                     {"byteOffset", compressed.size()},
                                                     {"byteLength", encoded.size()},
                                                     {"byteStride", stride},
                                                     {"count", count},
                                                     {"mode", mode},
                                                     {"filter", filter}};
    compressed += encoded;
    fallback_length += (view_length + 3) / 4 * 4;
    j["bufferViews"].push_back(view);
    return static_cast<int>(j["bufferViews"].size() - 1);
  };
  auto encode_vertices = [](const void* data, std::size_t count, std::size_t stride) {
    std::string encoded(meshopt_encodeVertexBufferBound(count, stride), '\0');
    encoded.resize(meshopt_encodeVertexBuffer(reinterpret_cast<unsigned char*>(encoded.data()),
                                              encoded.size(), data, count, stride));
    return encoded;
  };
  nlohmann::json& primitive = j["meshes"][0]["primitives"][0];
  const int position = primitive["attributes"]["POSITION"].get<int>();
  const std::vector<float> p = in.Floats(position, 3);
  const std::size_t n = p.size() / 3;
  float lo[3], hi[3];
  for (int c = 0; c < 3; ++c) {
    lo[c] = std::numeric_limits<float>::max();
    hi[c] = -lo[c];
    for (std::size_t v = 0; v < n; ++v) {
      lo[c] = std::min(lo[c], p[v * 3 + static_cast<std::size_t>(c)]);
      hi[c] = std::max(hi[c], p[v * 3 + static_cast<std::size_t>(c)]);
    }
  }
  const float extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  const float scale = extent / 16383.0f;  // One scale for all axes, as gltfpack does.
  std::vector<std::uint16_t> q(n * 4, 0);
  for (std::size_t v = 0; v < n; ++v) {
    for (int c = 0; c < 3; ++c)
      q[v * 4 + static_cast<std::size_t>(c)] = static_cast<std::uint16_t>(
          std::lround((p[v * 3 + static_cast<std::size_t>(c)] - lo[c]) / scale));
  }
  // Every accessor is rewritten in place (same index), so the JSON's references stay valid.
  for (std::size_t a = 0; a < j["accessors"].size(); ++a) {
    nlohmann::json& accessor = j["accessors"][a];
    const std::size_t count = accessor["count"].get<std::size_t>();
    accessor.erase("byteOffset");
    const bool is_position = static_cast<int>(a) == position;
    const bool is_normal = static_cast<int>(a) == primitive["attributes"]["NORMAL"].get<int>();
    bool is_target_position = false;
    for (const auto& target : primitive["targets"])
      is_target_position = is_target_position || target["POSITION"].get<std::size_t>() == a;
    if (static_cast<int>(a) == primitive["indices"].get<int>()) {
      const std::vector<std::uint32_t> indices = in.Indices(static_cast<int>(a));
      std::string encoded(meshopt_encodeIndexBufferBound(indices.size(), n), '\0');
      encoded.resize(meshopt_encodeIndexBuffer(reinterpret_cast<unsigned char*>(encoded.data()),
                                               encoded.size(), indices.data(), indices.size()));
      accessor["bufferView"] = add_compressed(encoded, 4, count, "TRIANGLES", "NONE");
    } else if (is_position) {
      accessor["bufferView"] =
          add_compressed(encode_vertices(q.data(), n, 8), 8, n, "ATTRIBUTES", "NONE");
      accessor["componentType"] = 5123;  // UNSIGNED_SHORT, not normalised.
      accessor["min"] = {0, 0, 0};
      accessor["max"] = {16383, 16383, 16383};
    } else if (is_normal) {
      const std::vector<float> normals = in.Floats(static_cast<int>(a), 3);
      std::vector<float> padded(n * 4, 0.0f);
      for (std::size_t v = 0; v < n; ++v) std::copy_n(&normals[v * 3], 3, &padded[v * 4]);
      std::vector<std::int8_t> oct(n * 4);
      meshopt_encodeFilterOct(oct.data(), n, 4, 8, padded.data());
      accessor["bufferView"] =
          add_compressed(encode_vertices(oct.data(), n, 4), 4, n, "ATTRIBUTES", "OCTAHEDRAL");
      accessor["componentType"] = 5120;  // BYTE, normalised.
      accessor["normalized"] = true;
    } else if (!in.OfFirstPrimitive(static_cast<int>(a))) {
      // The other meshes (an avatar's eyes, teeth, hair...) and the skin: compressed as they are.
      const std::size_t element = in.ElementSize(static_cast<int>(a));
      const std::string raw = in.AccessorBytes(static_cast<int>(a), element);
      accessor["bufferView"] = add_compressed(encode_vertices(raw.data(), count, element), element,
                                              count, "ATTRIBUTES", "NONE");
    } else {
      const int components = accessor["type"] == "VEC2" ? 2 : 3;
      std::vector<float> values = in.Floats(static_cast<int>(a), components);
      if (is_target_position) {
        for (float& d : values) d /= scale;  // In the quantised frame the node's scale undoes.
        for (std::size_t c = 0; c < 3 && accessor.contains("min"); ++c) {
          accessor["min"][c] = accessor["min"][c].get<double>() / scale;
          accessor["max"][c] = accessor["max"][c].get<double>() / scale;
        }
        std::vector<std::uint32_t> exp(values.size());
        meshopt_encodeFilterExp(exp.data(), n, 12, 15, values.data());
        accessor["bufferView"] =
            add_compressed(encode_vertices(exp.data(), n, 12), 12, n, "ATTRIBUTES", "EXPONENTIAL");
      } else {
        const std::size_t stride = static_cast<std::size_t>(components) * 4;
        accessor["bufferView"] = add_compressed(encode_vertices(values.data(), n, stride), stride,
                                                n, "ATTRIBUTES", "NONE");
      }
    }
  }
  j["buffers"][1]["byteLength"] = fallback_length;
  j["buffers"][1]["extensions"]["EXT_meshopt_compression"] = {{"fallback", true}};
  j["buffers"][0]["byteLength"] = compressed.size();
  out.bin = compressed;
  // The dequantisation node: a child of the mesh's node that carries the mesh, as gltfpack adds
  // (the face's node is rigid: a skinned mesh would take the dequantisation into its bind
  // matrices).
  nlohmann::json& head = j["nodes"][0];
  nlohmann::json child = {{"name", "dequantize"},
                          {"mesh", head["mesh"]},
                          {"translation", {lo[0], lo[1], lo[2]}},
                          {"scale", {scale, scale, scale}}};
  head.erase("mesh");
  head["children"] = {j["nodes"].size()};
  j["nodes"].push_back(child);  // Last: it may move `head`.
  out.Uses("EXT_meshopt_compression", true);
  out.Uses("KHR_mesh_quantization", true);
  return out.Bytes();
}

// Draco (sequential connectivity, so the decoded vertex order is the file's and the plain morph
// targets still line up; 16-bit positions): POSITION, NORMAL, TEXCOORD_0 and COLOR_0 and the
// indices go into one Draco payload; the morph targets stay as they are.
inline std::string DracoCopy(const std::string& glb_bytes) {
  Glb out = Glb::Parse(glb_bytes);
  nlohmann::json& primitive = out.json["meshes"][0]["primitives"][0];
  const std::vector<std::uint32_t> indices = out.Indices(primitive["indices"].get<int>());
  const std::size_t n =
      out.json["accessors"][primitive["attributes"]["POSITION"].get<int>()]["count"]
          .get<std::size_t>();
  draco::Mesh mesh;
  mesh.set_num_points(static_cast<std::uint32_t>(n));
  for (std::size_t f = 0; f + 2 < indices.size(); f += 3) {
    draco::Mesh::Face face;
    for (int k = 0; k < 3; ++k)
      face[k] = draco::PointIndex(indices[f + static_cast<std::size_t>(k)]);
    mesh.AddFace(face);
  }
  nlohmann::json ids = nlohmann::json::object();
  const std::pair<const char*, draco::GeometryAttribute::Type> kinds[] = {
      {"POSITION", draco::GeometryAttribute::POSITION},
      {"NORMAL", draco::GeometryAttribute::NORMAL},
      {"TEXCOORD_0", draco::GeometryAttribute::TEX_COORD},
      {"COLOR_0", draco::GeometryAttribute::COLOR}};
  for (const auto& [name, type] : kinds) {
    if (!primitive["attributes"].contains(name)) continue;
    const int accessor = primitive["attributes"][name].get<int>();
    const int components = out.json["accessors"][accessor]["type"] == "VEC2" ? 2 : 3;
    const std::vector<float> values = out.Floats(accessor, components);
    draco::GeometryAttribute attribute;
    attribute.Init(type, nullptr, static_cast<std::int8_t>(components), draco::DT_FLOAT32, false,
                   static_cast<std::int64_t>(sizeof(float)) * components, 0);
    const int id = mesh.AddAttribute(attribute, true, static_cast<std::uint32_t>(n));
    for (std::size_t v = 0; v < n; ++v) {
      mesh.attribute(id)->SetAttributeValue(
          draco::AttributeValueIndex(static_cast<std::uint32_t>(v)),
          &values[v * static_cast<std::size_t>(components)]);
    }
    ids[name] = mesh.attribute(id)->unique_id();
    out.json["accessors"][accessor].erase("bufferView");
    out.json["accessors"][accessor].erase("byteOffset");
  }
  out.json["accessors"][primitive["indices"].get<int>()].erase("bufferView");
  draco::Encoder encoder;
  encoder.SetEncodingMethod(draco::MESH_SEQUENTIAL_ENCODING);
  encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, 16);
  encoder.SetAttributeQuantization(draco::GeometryAttribute::NORMAL, 12);
  encoder.SetAttributeQuantization(draco::GeometryAttribute::TEX_COORD, 14);
  encoder.SetAttributeQuantization(draco::GeometryAttribute::COLOR, 10);
  draco::EncoderBuffer buffer;
  const draco::Status status = encoder.EncodeMeshToBuffer(mesh, &buffer);
  if (!status.ok()) throw std::runtime_error("draco: " + status.error_msg_string());
  const std::string payload(buffer.data(), buffer.size());
  const int view = out.AddView(payload, &out.bin, 0);
  out.json["buffers"][0]["byteLength"] = out.bin.size();
  primitive["extensions"]["KHR_draco_mesh_compression"] = {{"bufferView", view},
                                                           {"attributes", ids}};
  out.Uses("KHR_draco_mesh_compression", true);
  return out.Bytes();
}

}  // namespace facecast::gltf::testing
