#include "facecast/gltf/avatar_asset.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>

#include "extensions.h"
#include "facecast/gltf/glb.h"
#include "facecast/shared/files.h"
#include "facecast/shared/log.h"
#include "vrm_reader.h"

namespace facecast::gltf {
namespace {

// Extensions a file may require and still load: decoded (the first four) or, for KTX2 textures,
// loaded without the texture (the material falls back to its factors and vertex colours).
constexpr std::string_view kSupportedRequired[] = {
    "KHR_mesh_quantization", "EXT_meshopt_compression", "KHR_draco_mesh_compression",
    "EXT_texture_webp",      "KHR_texture_basisu",
};

// What the reader does with each extension it knows; anything else in extensionsUsed is ignored.
struct KnownExtension {
  std::string_view name;
  ExtensionUse use;
  std::string_view note;
};
constexpr KnownExtension kKnownExtensions[] = {
    {"KHR_mesh_quantization", ExtensionUse::kUsed, "integer attributes dequantised"},
    {"EXT_meshopt_compression", ExtensionUse::kUsed, "decoded with libmeshoptimizer"},
    {"KHR_draco_mesh_compression", ExtensionUse::kUsed, "decoded with libdraco"},
    {"EXT_texture_webp", ExtensionUse::kUsed, "decoded with libwebp"},
    {"KHR_texture_basisu", ExtensionUse::kIgnored,
     "no Debian KTX2/Basis decoder: those materials use their factors and vertex colours"},
    {"KHR_materials_unlit", ExtensionUse::kUsed, "drawn with the base colour only"},
    {"KHR_materials_specular", ExtensionUse::kApproximated,
     "specularFactor scales the one highlight"},
    {"KHR_materials_clearcoat", ExtensionUse::kApproximated,
     "clearcoatFactor adds to the one highlight"},
    {"KHR_materials_emissive_strength", ExtensionUse::kIgnored, "emission is not drawn"},
    {"KHR_materials_ior", ExtensionUse::kIgnored, "no effect on the viewer's shading"},
    {"KHR_materials_sheen", ExtensionUse::kIgnored, "no sheen lobe"},
    {"KHR_materials_transmission", ExtensionUse::kIgnored, "drawn opaque"},
    {"KHR_materials_volume", ExtensionUse::kIgnored, "drawn opaque"},
    {"KHR_materials_variants", ExtensionUse::kIgnored, "the default material is drawn"},
    {"KHR_texture_transform", ExtensionUse::kIgnored, "texture coordinates used as stored"},
    {"KHR_lights_punctual", ExtensionUse::kIgnored, "the viewer has its own light"},
    {"VRMC_vrm", ExtensionUse::kUsed, "VRM 1.0"},
    {"VRM", ExtensionUse::kUsed, "VRM 0.x"},
    {"VRMC_materials_mtoon", ExtensionUse::kApproximated,
     "MToon drawn lit with the base colour and texture (no shade colour, rim, outline or matcap)"},
    {"VRMC_springBone", ExtensionUse::kIgnored,
     "no spring physics: hair and clothes keep their bind pose"},
    {"VRMC_node_constraint", ExtensionUse::kIgnored, "node constraints are not evaluated"},
    {"VRMC_vrm_animation", ExtensionUse::kIgnored, "VRM animations are not played"},
};

// Everything the loader reads goes through these checks, so a malformed file produces an error
// naming the file and the element instead of reading out of bounds.
class Reader {
 public:
  Reader(const tinygltf::Model& model, std::string source)
      : model_(model), source_(std::move(source)) {}

  Status Error(const std::string& what) const { return Status::Error(source_ + ": " + what); }

  // Values decoded from a compressed primitive (Draco) for an accessor that has no bufferView.
  void SetDecoded(int accessor, std::vector<float> values) {
    decoded_floats_[accessor] = std::move(values);
  }
  void SetDecodedIndices(int accessor, std::vector<std::uint32_t> indices) {
    decoded_indices_[accessor] = std::move(indices);
  }

  // The bytes of a whole bufferView (a Draco payload).
  Result<std::string_view> ViewBytes(int view_index, const std::string& where) const {
    const std::uint8_t* base = nullptr;
    std::size_t stride = 0;
    FACECAST_RETURN_IF_ERROR(
        Locate(view_index, 0, 0, 1, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, where, &base, &stride));
    return std::string_view(reinterpret_cast<const char*>(base),
                            model_.bufferViews[static_cast<std::size_t>(view_index)].byteLength);
  }

  // Reads accessor `index` as floats, `components` per element (normalised integers are scaled to
  // [0,1] or [-1,1] as glTF defines, other integers converted). Sparse accessors are applied.
  Status ReadFloats(int index, int components, const std::string& what,
                    std::vector<float>* out) const {
    out->clear();
    if (index < 0 || index >= static_cast<int>(model_.accessors.size())) {
      return Error(what + ": accessor " + std::to_string(index) + " does not exist");
    }
    const tinygltf::Accessor& accessor = model_.accessors[static_cast<std::size_t>(index)];
    const std::string where = what + " (accessor " + std::to_string(index) + ")";
    if (tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(accessor.type)) != components) {
      return Error(where + ": expected " + std::to_string(components) + " components per element");
    }
    const int component_size =
        tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(accessor.componentType));
    if (component_size <= 0 || accessor.componentType == TINYGLTF_COMPONENT_TYPE_DOUBLE) {
      return Error(where + ": unsupported component type " +
                   std::to_string(accessor.componentType));
    }
    if (accessor.count > (std::size_t{1} << 26))
      return Error(where + ": implausible count " + std::to_string(accessor.count));
    if (auto it = decoded_floats_.find(index); it != decoded_floats_.end()) {
      if (it->second.size() != accessor.count * static_cast<std::size_t>(components))
        return Error(where + ": the compressed data holds " +
                     std::to_string(it->second.size() / static_cast<std::size_t>(components)) +
                     " elements, the accessor says " + std::to_string(accessor.count));
      *out = it->second;
      return Status::Ok();
    }
    out->assign(accessor.count * static_cast<std::size_t>(components), 0.0f);
    if (accessor.bufferView >= 0) {
      FACECAST_RETURN_IF_ERROR(ReadElements(accessor.bufferView, accessor.byteOffset,
                                            accessor.count, components, accessor.componentType,
                                            accessor.normalized, where, out->data()));
    }
    if (!accessor.sparse.isSparse) return Status::Ok();
    const auto count = static_cast<std::size_t>(std::max(accessor.sparse.count, 0));
    std::vector<float> indices(count);
    FACECAST_RETURN_IF_ERROR(ReadElements(
        accessor.sparse.indices.bufferView,
        static_cast<std::size_t>(accessor.sparse.indices.byteOffset), count, 1,
        accessor.sparse.indices.componentType, false, where + " sparse indices", indices.data()));
    std::vector<float> values(count * static_cast<std::size_t>(components));
    FACECAST_RETURN_IF_ERROR(ReadElements(
        accessor.sparse.values.bufferView,
        static_cast<std::size_t>(accessor.sparse.values.byteOffset), count, components,
        accessor.componentType, accessor.normalized, where + " sparse values", values.data()));
    for (std::size_t i = 0; i < count; ++i) {
      const auto target = static_cast<std::size_t>(indices[i]);
      if (indices[i] < 0 || target >= accessor.count) {
        return Error(where + ": sparse index " + std::to_string(target) + " out of range");
      }
      std::copy_n(&values[i * static_cast<std::size_t>(components)], components,
                  &(*out)[target * static_cast<std::size_t>(components)]);
    }
    return Status::Ok();
  }

  Status ReadIndices(int index, std::size_t vertex_count, const std::string& what,
                     std::vector<std::uint32_t>* out) const {
    if (index < 0 || index >= static_cast<int>(model_.accessors.size())) {
      return Error(what + ": index accessor " + std::to_string(index) + " does not exist");
    }
    const tinygltf::Accessor& accessor = model_.accessors[static_cast<std::size_t>(index)];
    const int type = accessor.componentType;
    if (type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
        type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
        type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
      return Error(what + ": indices must be unsigned byte, short or int");
    }
    if (auto it = decoded_indices_.find(index); it != decoded_indices_.end()) {
      for (std::uint32_t v : it->second) {
        if (v >= vertex_count)
          return Error(what + ": index " + std::to_string(v) + " out of range (" +
                       std::to_string(vertex_count) + " vertices)");
      }
      *out = it->second;
      return Status::Ok();
    }
    if (accessor.bufferView < 0) return Error(what + ": indices have no bufferView");
    const std::uint8_t* base = nullptr;
    std::size_t stride = 0;
    FACECAST_RETURN_IF_ERROR(Locate(accessor.bufferView, accessor.byteOffset, accessor.count, 1,
                                    type, what, &base, &stride));
    out->resize(accessor.count);
    for (std::size_t i = 0; i < accessor.count; ++i) {
      const std::uint8_t* p = base + i * stride;
      std::uint32_t v = 0;
      if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) v = *p;
      if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
        std::uint16_t s;
        std::memcpy(&s, p, 2);
        v = s;
      }
      if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) std::memcpy(&v, p, 4);
      if (v >= vertex_count) {
        return Error(what + ": index " + std::to_string(v) + " out of range (" +
                     std::to_string(vertex_count) + " vertices)");
      }
      (*out)[i] = v;
    }
    return Status::Ok();
  }

 private:
  Status Locate(int view_index, std::size_t byte_offset, std::size_t count, int components,
                int component_type, const std::string& where, const std::uint8_t** base,
                std::size_t* stride) const {
    if (view_index < 0 || view_index >= static_cast<int>(model_.bufferViews.size())) {
      return Error(where + ": bufferView " + std::to_string(view_index) + " does not exist");
    }
    const tinygltf::BufferView& view = model_.bufferViews[static_cast<std::size_t>(view_index)];
    if (view.buffer < 0 || view.buffer >= static_cast<int>(model_.buffers.size())) {
      return Error(where + ": buffer " + std::to_string(view.buffer) + " does not exist");
    }
    const tinygltf::Buffer& buffer = model_.buffers[static_cast<std::size_t>(view.buffer)];
    if (view.byteOffset > buffer.data.size() ||
        view.byteLength > buffer.data.size() - view.byteOffset) {
      return Error(where + ": bufferView " + std::to_string(view_index) +
                   " runs past the end of buffer " + std::to_string(view.buffer) + " (" +
                   std::to_string(buffer.data.size()) + " bytes)");
    }
    const auto element = static_cast<std::size_t>(tinygltf::GetComponentSizeInBytes(
                             static_cast<std::uint32_t>(component_type))) *
                         static_cast<std::size_t>(components);
    *stride = view.byteStride != 0 ? view.byteStride : element;
    if (count > 0) {
      const std::size_t need = byte_offset + (count - 1) * *stride + element;
      if (need > view.byteLength) {
        return Error(where + ": needs " + std::to_string(need) + " bytes but bufferView " +
                     std::to_string(view_index) + " has " + std::to_string(view.byteLength));
      }
    }
    *base = buffer.data.data() + view.byteOffset + byte_offset;
    return Status::Ok();
  }

  Status ReadElements(int view_index, std::size_t byte_offset, std::size_t count, int components,
                      int type, bool normalized, const std::string& where, float* out) const {
    const std::uint8_t* base = nullptr;
    std::size_t stride = 0;
    FACECAST_RETURN_IF_ERROR(
        Locate(view_index, byte_offset, count, components, type, where, &base, &stride));
    const int size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(type));
    for (std::size_t i = 0; i < count; ++i) {
      for (int c = 0; c < components; ++c) {
        const std::uint8_t* p = base + i * stride + static_cast<std::size_t>(c * size);
        float v = 0.0f;
        switch (type) {
          case TINYGLTF_COMPONENT_TYPE_FLOAT:
            std::memcpy(&v, p, 4);
            break;
          case TINYGLTF_COMPONENT_TYPE_BYTE: {
            std::int8_t x;
            std::memcpy(&x, p, 1);
            v = normalized ? std::max(x / 127.0f, -1.0f) : x;
            break;
          }
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
            std::uint8_t x = *p;
            v = normalized ? x / 255.0f : x;
            break;
          }
          case TINYGLTF_COMPONENT_TYPE_SHORT: {
            std::int16_t x;
            std::memcpy(&x, p, 2);
            v = normalized ? std::max(x / 32767.0f, -1.0f) : x;
            break;
          }
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            std::uint16_t x;
            std::memcpy(&x, p, 2);
            v = normalized ? x / 65535.0f : x;
            break;
          }
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
            std::uint32_t x;
            std::memcpy(&x, p, 4);
            v = static_cast<float>(x);
            break;
          }
          case TINYGLTF_COMPONENT_TYPE_INT: {
            std::int32_t x;
            std::memcpy(&x, p, 4);
            v = static_cast<float>(x);
            break;
          }
          default:
            return Error(where + ": unsupported component type");
        }
        if (!std::isfinite(v))
          return Error(where + ": element " + std::to_string(i) + " is not a finite number");
        out[i * static_cast<std::size_t>(components) + static_cast<std::size_t>(c)] = v;
      }
    }
    return Status::Ok();
  }

  const tinygltf::Model& model_;
  std::string source_;
  std::map<int, std::vector<float>> decoded_floats_;
  std::map<int, std::vector<std::uint32_t>> decoded_indices_;
};

// KHR_draco_mesh_compression: each compressed primitive's attributes and indices are decoded up
// front and handed to the reader for the accessors they replace (morph targets stay plain).
Result<int> DecodeDracoPrimitives(const tinygltf::Model& model, Reader* reader) {
  int decoded = 0;
  for (std::size_t m = 0; m < model.meshes.size(); ++m) {
    for (std::size_t p = 0; p < model.meshes[m].primitives.size(); ++p) {
      const tinygltf::Primitive& primitive = model.meshes[m].primitives[p];
      auto it = primitive.extensions.find("KHR_draco_mesh_compression");
      if (it == primitive.extensions.end()) continue;
      const std::string where =
          "mesh '" + model.meshes[m].name + "' primitive " + std::to_string(p);
      if (!it->second.IsObject() || !it->second.Has("bufferView"))
        return reader->Error(where + " KHR_draco_mesh_compression: no bufferView");
      Result<std::string_view> bytes = reader->ViewBytes(
          it->second.Get("bufferView").GetNumberAsInt(), where + " KHR_draco_mesh_compression");
      if (!bytes.ok()) return bytes.status();
      Result<detail::DracoPrimitive> draco =
          detail::DecodeDracoPrimitive(model, primitive, *bytes, where);
      if (!draco.ok()) return reader->Error(draco.message());
      for (auto& [accessor, values] : draco->attributes)
        reader->SetDecoded(accessor, std::move(values));
      if (draco->indices_accessor >= 0)
        reader->SetDecodedIndices(draco->indices_accessor, std::move(draco->indices));
      ++decoded;
    }
  }
  return decoded;
}

template <typename Vec, int N>
void Unpack(const std::vector<float>& flat, std::vector<Vec>* out) {
  out->resize(flat.size() / N);
  for (std::size_t i = 0; i < out->size(); ++i) {
    for (int c = 0; c < N; ++c) (*out)[i][c] = flat[i * N + static_cast<std::size_t>(c)];
  }
}

void ComputeNormals(Primitive* p) {
  p->normals.assign(p->positions.size(), glm::vec3(0.0f));
  for (std::size_t i = 0; i + 2 < p->indices.size(); i += 3) {
    const glm::vec3& a = p->positions[p->indices[i]];
    const glm::vec3& b = p->positions[p->indices[i + 1]];
    const glm::vec3& c = p->positions[p->indices[i + 2]];
    const glm::vec3 n = glm::cross(b - a, c - a);
    for (int k = 0; k < 3; ++k) p->normals[p->indices[i + static_cast<std::size_t>(k)]] += n;
  }
  for (glm::vec3& n : p->normals) {
    const float length = glm::length(n);
    n = length > 0.0f ? n / length : glm::vec3(0.0f, 0.0f, 1.0f);
  }
}

// tinygltf writes an unset mode as -1 ("mode": -1); files made that way mean the default,
// triangles.
int ModeOf(const tinygltf::Primitive& primitive) {
  return primitive.mode < 0 ? TINYGLTF_MODE_TRIANGLES : primitive.mode;
}

Status ToTriangles(int mode, const std::string& where, const Reader& reader,
                   std::vector<std::uint32_t>* indices) {
  if (mode == TINYGLTF_MODE_TRIANGLES) {
    if (indices->size() % 3 != 0)
      return reader.Error(where + ": triangle list with " + std::to_string(indices->size()) +
                          " indices (not a multiple of 3)");
    return Status::Ok();
  }
  std::vector<std::uint32_t> list;
  const std::vector<std::uint32_t>& in = *indices;
  for (std::size_t i = 2; i < in.size(); ++i) {
    if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      if (i % 2 == 0)
        list.insert(list.end(), {in[i - 2], in[i - 1], in[i]});
      else
        list.insert(list.end(), {in[i - 1], in[i - 2], in[i]});
    } else {
      list.insert(list.end(), {in[0], in[i - 1], in[i]});
    }
  }
  *indices = std::move(list);
  return Status::Ok();
}

std::vector<std::string> TargetNamesFromExtras(const tinygltf::Mesh& mesh) {
  std::vector<std::string> names;
  if (!mesh.extras.IsObject() || !mesh.extras.Has("targetNames")) return names;
  const tinygltf::Value& list = mesh.extras.Get("targetNames");
  if (!list.IsArray()) return names;
  for (std::size_t i = 0; i < list.ArrayLen(); ++i) {
    const tinygltf::Value& name = list.Get(static_cast<int>(i));
    names.push_back(name.IsString() ? name.Get<std::string>() : std::string());
  }
  return names;
}

Status ReadPrimitive(const tinygltf::Model& model, const Reader& reader,
                     const tinygltf::Primitive& in, const std::string& where, Primitive* out) {
  auto attribute = [&](const char* name) {
    auto it = in.attributes.find(name);
    return it == in.attributes.end() ? -1 : it->second;
  };
  std::vector<float> flat;
  const int position = attribute("POSITION");
  if (position < 0) return reader.Error(where + ": has no POSITION attribute");
  FACECAST_RETURN_IF_ERROR(reader.ReadFloats(position, 3, where + " POSITION", &flat));
  Unpack<glm::vec3, 3>(flat, &out->positions);
  const std::size_t n = out->positions.size();
  if (n == 0) return reader.Error(where + ": POSITION has no vertices");

  auto read_matching = [&](int accessor, int components, const char* what,
                           std::vector<float>* values) -> Status {
    FACECAST_RETURN_IF_ERROR(reader.ReadFloats(accessor, components, where + " " + what, values));
    if (values->size() != n * static_cast<std::size_t>(components)) {
      return reader.Error(where + " " + what + ": " +
                          std::to_string(values->size() / static_cast<std::size_t>(components)) +
                          " elements, expected " + std::to_string(n) + " (one per vertex)");
    }
    return Status::Ok();
  };
  if (in.indices >= 0) {
    FACECAST_RETURN_IF_ERROR(reader.ReadIndices(in.indices, n, where + " indices", &out->indices));
  } else {
    out->indices.resize(n);
    for (std::size_t i = 0; i < n; ++i) out->indices[i] = static_cast<std::uint32_t>(i);
  }
  FACECAST_RETURN_IF_ERROR(ToTriangles(ModeOf(in), where, reader, &out->indices));

  if (const int normal = attribute("NORMAL"); normal >= 0) {
    FACECAST_RETURN_IF_ERROR(read_matching(normal, 3, "NORMAL", &flat));
    Unpack<glm::vec3, 3>(flat, &out->normals);
  } else {
    ComputeNormals(out);
  }
  if (const int uv = attribute("TEXCOORD_0"); uv >= 0) {
    FACECAST_RETURN_IF_ERROR(read_matching(uv, 2, "TEXCOORD_0", &flat));
    Unpack<glm::vec2, 2>(flat, &out->uvs);
  }
  if (const int color = attribute("COLOR_0"); color >= 0) {
    if (static_cast<std::size_t>(color) >= model.accessors.size())
      return reader.Error(where + " COLOR_0: accessor " + std::to_string(color) +
                          " does not exist");
    const auto& accessor = model.accessors[static_cast<std::size_t>(color)];
    const bool rgb = accessor.type == TINYGLTF_TYPE_VEC3;
    if (!rgb && accessor.type != TINYGLTF_TYPE_VEC4)
      return reader.Error(where + " COLOR_0: expected VEC3 or VEC4 elements");
    FACECAST_RETURN_IF_ERROR(read_matching(color, rgb ? 3 : 4, "COLOR_0", &flat));
    out->colors.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      if (rgb) {
        out->colors[i] = glm::vec4(flat[3 * i], flat[3 * i + 1], flat[3 * i + 2], 1.0f);
      } else {
        out->colors[i] = glm::vec4(flat[4 * i], flat[4 * i + 1], flat[4 * i + 2], flat[4 * i + 3]);
      }
    }
  }
  const int joints = attribute("JOINTS_0");
  const int weights = attribute("WEIGHTS_0");
  if ((joints >= 0) != (weights >= 0))
    return reader.Error(where + ": JOINTS_0 and WEIGHTS_0 must come together");
  if (joints >= 0) {
    FACECAST_RETURN_IF_ERROR(read_matching(joints, 4, "JOINTS_0", &flat));
    out->joints.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      for (int c = 0; c < 4; ++c)
        out->joints[i][c] = static_cast<std::uint16_t>(flat[i * 4 + static_cast<std::size_t>(c)]);
    }
    FACECAST_RETURN_IF_ERROR(read_matching(weights, 4, "WEIGHTS_0", &flat));
    Unpack<glm::vec4, 4>(flat, &out->joint_weights);
  }
  out->material = in.material;
  if (in.material >= static_cast<int>(model.materials.size())) {
    return reader.Error(where + ": material " + std::to_string(in.material) + " does not exist");
  }
  for (std::size_t t = 0; t < in.targets.size(); ++t) {
    const std::string target_where = where + " target " + std::to_string(t);
    auto& dp = out->position_deltas.emplace_back(n, glm::vec3(0.0f));
    auto& dn = out->normal_deltas.emplace_back(n, glm::vec3(0.0f));
    for (const auto& [name, accessor] : in.targets[t]) {
      if (name != "POSITION" && name != "NORMAL")
        continue;  // TANGENT deltas are not used by our shading.
      FACECAST_RETURN_IF_ERROR(reader.ReadFloats(accessor, 3, target_where + " " + name, &flat));
      if (flat.size() != n * 3) {
        return reader.Error(target_where + " " + name + ": " + std::to_string(flat.size() / 3) +
                            " elements, expected " + std::to_string(n));
      }
      Unpack<glm::vec3, 3>(flat, name == "POSITION" ? &dp : &dn);
    }
  }
  return Status::Ok();
}

Status ReadMeshes(const tinygltf::Model& model, const Reader& reader, AvatarAsset* asset) {
  for (std::size_t m = 0; m < model.meshes.size(); ++m) {
    const tinygltf::Mesh& in = model.meshes[m];
    Mesh mesh;
    mesh.name = in.name.empty() ? "mesh" + std::to_string(m) : in.name;
    const std::string where = "mesh '" + mesh.name + "'";
    std::size_t target_count = 0;
    for (std::size_t p = 0; p < in.primitives.size(); ++p) {
      const tinygltf::Primitive& primitive = in.primitives[p];
      const std::string primitive_where = where + " primitive " + std::to_string(p);
      const int mode = ModeOf(primitive);
      if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
          mode != TINYGLTF_MODE_TRIANGLE_FAN) {
        FACECAST_LOG_WARNING("%s: %s: mode %d (points or lines) is not drawn",
                             asset->source.c_str(), primitive_where.c_str(), primitive.mode);
        continue;
      }
      if (!mesh.primitives.empty() && primitive.targets.size() != target_count) {
        return reader.Error(primitive_where + ": has " + std::to_string(primitive.targets.size()) +
                            " morph targets but the mesh's other primitives have " +
                            std::to_string(target_count));
      }
      target_count = primitive.targets.size();
      FACECAST_RETURN_IF_ERROR(ReadPrimitive(model, reader, primitive, primitive_where,
                                             &mesh.primitives.emplace_back()));
    }
    mesh.target_names = TargetNamesFromExtras(in);
    if (!mesh.target_names.empty() && mesh.target_names.size() != target_count) {
      return reader.Error(where + ": extras.targetNames has " +
                          std::to_string(mesh.target_names.size()) + " names for " +
                          std::to_string(target_count) + " morph targets");
    }
    mesh.target_names.resize(target_count);
    for (std::size_t t = 0; t < target_count; ++t) {
      if (!mesh.target_names[t].empty()) continue;
      const auto& targets = in.primitives.empty() ? std::vector<std::map<std::string, int>>()
                                                  : in.primitives[0].targets;
      if (t < targets.size()) {
        auto it = targets[t].find("POSITION");
        if (it != targets[t].end() && it->second >= 0 &&
            it->second < static_cast<int>(model.accessors.size())) {
          mesh.target_names[t] = model.accessors[static_cast<std::size_t>(it->second)].name;
        }
      }
      if (mesh.target_names[t].empty()) mesh.target_names[t] = "target" + std::to_string(t);
    }
    mesh.default_weights.assign(target_count, 0.0f);
    for (std::size_t t = 0; t < std::min(target_count, in.weights.size()); ++t) {
      mesh.default_weights[t] = static_cast<float>(in.weights[t]);
    }
    mesh.first_target = asset->target_count;
    asset->target_count += static_cast<int>(target_count);
    asset->meshes.push_back(std::move(mesh));
  }
  return Status::Ok();
}

// The image a texture shows: EXT_texture_webp's source (we decode WebP), else the core source,
// else KHR_texture_basisu's (a KTX2 image we can only name).
int TextureSource(const tinygltf::Texture& texture) {
  for (const char* extension : {"EXT_texture_webp", "KHR_texture_basisu"}) {
    auto it = texture.extensions.find(extension);
    if (it != texture.extensions.end() && it->second.IsObject() && it->second.Has("source")) {
      const int source = it->second.Get("source").GetNumberAsInt();
      if (std::string_view(extension) == "EXT_texture_webp" || texture.source < 0) return source;
    }
  }
  return texture.source;
}

float NumberOr(const tinygltf::Value& object, const char* key, float otherwise) {
  if (!object.IsObject() || !object.Has(key) || !object.Get(key).IsNumber()) return otherwise;
  return static_cast<float>(object.Get(key).GetNumberAsDouble());
}

Status ReadMaterialsAndImages(const tinygltf::Model& model, const Reader& reader,
                              const LoadOptions& options, const detail::ImageLoadLog& images,
                              AvatarAsset* asset) {
  for (const tinygltf::Image& in : model.images) {
    Image image;
    if (options.decode_images && !in.image.empty() && in.width > 0 && in.height > 0 &&
        in.component > 0) {
      const std::size_t pixels =
          static_cast<std::size_t>(in.width) * static_cast<std::size_t>(in.height);
      const std::size_t bytes_per_channel = in.bits == 16 ? 2 : 1;
      const auto channels = static_cast<std::size_t>(in.component);
      if (in.image.size() >= pixels * channels * bytes_per_channel) {
        image.width = in.width;
        image.height = in.height;
        image.rgba.resize(pixels * 4);
        for (std::size_t i = 0; i < pixels; ++i) {
          for (std::size_t c = 0; c < 4; ++c) {
            std::uint8_t v = 255;
            if (c < channels)
              v = in.image[(i * channels + c) * bytes_per_channel + (bytes_per_channel - 1)];
            else if (c < 3)
              v = in.image[(i * channels) * bytes_per_channel + (bytes_per_channel - 1)];  // grey
            image.rgba[i * 4 + c] = v;
          }
        }
      }
    }
    asset->images.push_back(std::move(image));
  }
  for (const tinygltf::Material& in : model.materials) {
    Material material;
    material.name = in.name;
    const auto& factor = in.pbrMetallicRoughness.baseColorFactor;
    if (factor.size() == 4)
      material.base_color_factor = glm::vec4(factor[0], factor[1], factor[2], factor[3]);
    const int texture = in.pbrMetallicRoughness.baseColorTexture.index;
    if (texture >= 0) {
      if (texture >= static_cast<int>(model.textures.size())) {
        return reader.Error("material '" + in.name + "': texture " + std::to_string(texture) +
                            " does not exist");
      }
      const int source = TextureSource(model.textures[static_cast<std::size_t>(texture)]);
      if (source >= 0 && source < static_cast<int>(asset->images.size()) &&
          !asset->images[static_cast<std::size_t>(source)].rgba.empty()) {
        material.base_color_image = source;
      } else if (options.decode_images && source >= 0 &&
                 std::find(images.ktx2_images.begin(), images.ktx2_images.end(), source) !=
                     images.ktx2_images.end()) {
        const std::string& image_name = model.images[static_cast<std::size_t>(source)].name;
        asset->warnings.push_back(
            "material '" + in.name + "': base colour texture " + std::to_string(texture) +
            " (image " + std::to_string(source) +
            (image_name.empty() ? "" : " '" + image_name + "'") +
            ") is KTX2/Basis Universal, which no Debian library decodes: drawn with the base "
            "colour factor and vertex colours instead");
      }
      if (in.pbrMetallicRoughness.baseColorTexture.texCoord != 0) {
        FACECAST_LOG_WARNING("%s: material '%s' uses TEXCOORD_%d; TEXCOORD_0 is used instead",
                             asset->source.c_str(), in.name.c_str(),
                             in.pbrMetallicRoughness.baseColorTexture.texCoord);
      }
    }
    if (in.alphaMode == "MASK") material.alpha_mode = AlphaMode::kMask;
    if (in.alphaMode == "BLEND") material.alpha_mode = AlphaMode::kBlend;
    material.alpha_cutoff = static_cast<float>(in.alphaCutoff);
    material.double_sided = in.doubleSided;
    material.unlit = in.extensions.count("KHR_materials_unlit") > 0;
    if (auto it = in.extensions.find("KHR_materials_specular"); it != in.extensions.end())
      material.specular = NumberOr(it->second, "specularFactor", 1.0f);
    if (auto it = in.extensions.find("KHR_materials_clearcoat"); it != in.extensions.end())
      material.specular += NumberOr(it->second, "clearcoatFactor", 0.0f);
    asset->materials.push_back(std::move(material));
  }
  return Status::Ok();
}

Status ReadNodesAndSkins(const tinygltf::Model& model, const Reader& reader, AvatarAsset* asset) {
  const int count = static_cast<int>(model.nodes.size());
  asset->nodes.resize(model.nodes.size());
  for (int i = 0; i < count; ++i) {
    const tinygltf::Node& in = model.nodes[static_cast<std::size_t>(i)];
    Node& node = asset->nodes[static_cast<std::size_t>(i)];
    node.name = in.name;
    if (in.matrix.size() == 16) {
      node.has_matrix = true;
      for (int k = 0; k < 16; ++k)
        glm::value_ptr(node.matrix)[k] = static_cast<float>(in.matrix[static_cast<std::size_t>(k)]);
    }
    if (in.translation.size() == 3)
      node.translation = glm::vec3(in.translation[0], in.translation[1], in.translation[2]);
    if (in.rotation.size() == 4) {
      node.rotation = glm::normalize(
          glm::quat(static_cast<float>(in.rotation[3]), static_cast<float>(in.rotation[0]),
                    static_cast<float>(in.rotation[1]), static_cast<float>(in.rotation[2])));
    }
    if (in.scale.size() == 3) node.scale = glm::vec3(in.scale[0], in.scale[1], in.scale[2]);
    if (in.mesh >= static_cast<int>(model.meshes.size()))
      return reader.Error("node " + std::to_string(i) + ": mesh " + std::to_string(in.mesh) +
                          " does not exist");
    if (in.skin >= static_cast<int>(model.skins.size()))
      return reader.Error("node " + std::to_string(i) + ": skin " + std::to_string(in.skin) +
                          " does not exist");
    node.mesh = in.mesh;
    node.skin = in.skin;
    for (int child : in.children) {
      if (child < 0 || child >= count || child == i) {
        return reader.Error("node " + std::to_string(i) + ": child " + std::to_string(child) +
                            " does not exist");
      }
      Node& c = asset->nodes[static_cast<std::size_t>(child)];
      if (c.parent >= 0)
        return reader.Error("node " + std::to_string(child) + " has two parents (" +
                            std::to_string(c.parent) + " and " + std::to_string(i) + ")");
      c.parent = i;
      node.children.push_back(child);
    }
  }
  // Roots of the displayed scene.
  const int scene = model.defaultScene >= 0 ? model.defaultScene : (model.scenes.empty() ? -1 : 0);
  if (scene >= static_cast<int>(model.scenes.size()))
    return reader.Error("default scene " + std::to_string(scene) + " does not exist");
  if (scene >= 0) {
    for (int root : model.scenes[static_cast<std::size_t>(scene)].nodes) {
      if (root < 0 || root >= count)
        return reader.Error("scene node " + std::to_string(root) + " does not exist");
      if (asset->nodes[static_cast<std::size_t>(root)].parent >= 0)
        return reader.Error("scene root " + std::to_string(root) + " has a parent");
      asset->roots.push_back(root);
    }
  } else {
    for (int i = 0; i < count; ++i) {
      if (asset->nodes[static_cast<std::size_t>(i)].parent < 0) asset->roots.push_back(i);
    }
  }
  // Parents before children; a cycle leaves nodes unreached, which a root-less cycle cannot cause
  // harm with since only reached nodes are drawn.
  std::vector<int> stack(asset->roots.rbegin(), asset->roots.rend());
  std::vector<bool> seen(model.nodes.size(), false);
  while (!stack.empty()) {
    const int n = stack.back();
    stack.pop_back();
    if (seen[static_cast<std::size_t>(n)])
      return reader.Error("node " + std::to_string(n) + " is reached twice (cycle)");
    seen[static_cast<std::size_t>(n)] = true;
    asset->node_order.push_back(n);
    const auto& children = asset->nodes[static_cast<std::size_t>(n)].children;
    for (auto it = children.rbegin(); it != children.rend(); ++it) stack.push_back(*it);
  }
  for (const tinygltf::Skin& in : model.skins) {
    Skin skin;
    skin.name = in.name;
    for (int joint : in.joints) {
      if (joint < 0 || joint >= count)
        return reader.Error("skin '" + in.name + "': joint node " + std::to_string(joint) +
                            " does not exist");
      skin.joints.push_back(joint);
    }
    skin.inverse_bind.assign(skin.joints.size(), glm::mat4(1.0f));
    if (in.inverseBindMatrices >= 0) {
      std::vector<float> flat;
      FACECAST_RETURN_IF_ERROR(reader.ReadFloats(
          in.inverseBindMatrices, 16, "skin '" + in.name + "' inverseBindMatrices", &flat));
      if (flat.size() != skin.joints.size() * 16)
        return reader.Error("skin '" + in.name +
                            "': inverseBindMatrices count differs from joint count");
      for (std::size_t j = 0; j < skin.joints.size(); ++j)
        std::memcpy(glm::value_ptr(skin.inverse_bind[j]), &flat[j * 16], 64);
    }
    asset->skins.push_back(std::move(skin));
  }
  // Skinned primitives must not name joints their skin lacks.
  for (const Node& node : asset->nodes) {
    if (node.mesh < 0) continue;
    const Mesh& mesh = asset->meshes[static_cast<std::size_t>(node.mesh)];
    const std::size_t joint_count =
        node.skin >= 0 ? asset->skins[static_cast<std::size_t>(node.skin)].joints.size() : 0;
    for (const Primitive& p : mesh.primitives) {
      if (p.joints.empty()) continue;
      if (node.skin < 0) continue;  // Drawn rigidly, as glTF viewers do.
      for (const glm::u16vec4& j : p.joints) {
        for (int c = 0; c < 4; ++c) {
          if (j[c] >= joint_count)
            return reader.Error("mesh '" + mesh.name + "': joint " + std::to_string(j[c]) +
                                " out of range (skin has " + std::to_string(joint_count) + ")");
        }
      }
    }
  }
  return Status::Ok();
}

void ComputeBounds(AvatarAsset* asset) {
  std::vector<glm::mat4> world(asset->nodes.size(), glm::mat4(1.0f));
  for (int n : asset->node_order) {
    const Node& node = asset->nodes[static_cast<std::size_t>(n)];
    world[static_cast<std::size_t>(n)] =
        (node.parent >= 0 ? world[static_cast<std::size_t>(node.parent)] : glm::mat4(1.0f)) *
        node.LocalMatrix();
  }
  glm::vec3 lo(std::numeric_limits<float>::max());
  glm::vec3 hi(-std::numeric_limits<float>::max());
  for (int n : asset->node_order) {
    const Node& node = asset->nodes[static_cast<std::size_t>(n)];
    if (node.mesh < 0) continue;
    std::vector<glm::mat4> joints;
    if (node.skin >= 0) {
      const Skin& skin = asset->skins[static_cast<std::size_t>(node.skin)];
      for (std::size_t j = 0; j < skin.joints.size(); ++j) {
        joints.push_back(world[static_cast<std::size_t>(skin.joints[j])] * skin.inverse_bind[j]);
      }
    }
    for (const Primitive& p : asset->meshes[static_cast<std::size_t>(node.mesh)].primitives) {
      const bool skinned = !joints.empty() && !p.joints.empty();
      for (std::uint32_t index : p.indices) {
        glm::mat4 m = world[static_cast<std::size_t>(n)];
        if (skinned) {
          // A skinned mesh ignores its node's transform (glTF): its bind pose is where the joints
          // put it.
          m = glm::mat4(0.0f);
          for (int k = 0; k < 4; ++k) m += p.joint_weights[index][k] * joints[p.joints[index][k]];
        }
        const glm::vec3 w = glm::vec3(m * glm::vec4(p.positions[index], 1.0f));
        lo = glm::min(lo, w);
        hi = glm::max(hi, w);
      }
    }
  }
  if (lo.x > hi.x) lo = hi = glm::vec3(0.0f);
  asset->bounds_min = lo;
  asset->bounds_max = hi;
  asset->face_min = lo;
  asset->face_max = hi;
  // The face of a rigged body: vertices whose strongest joint is the head or one under it.
  const HeadRig rig = FindHeadRig(*asset);
  asset->head_joint = rig.head;
  asset->neck_joint = rig.neck;
  if (rig.head < 0) return;
  std::vector<bool> under_head(asset->nodes.size(), false);
  for (int n : asset->node_order) {
    const Node& node = asset->nodes[static_cast<std::size_t>(n)];
    under_head[static_cast<std::size_t>(n)] =
        n == rig.head || (node.parent >= 0 && under_head[static_cast<std::size_t>(node.parent)]);
  }
  glm::vec3 face_lo(std::numeric_limits<float>::max()), face_hi(-std::numeric_limits<float>::max());
  for (int n : asset->node_order) {
    const Node& node = asset->nodes[static_cast<std::size_t>(n)];
    if (node.mesh < 0) continue;
    if (node.skin < 0) {
      // A rigid mesh under the head joint (a face, eyes, a hat) is part of the face.
      if (!under_head[static_cast<std::size_t>(n)]) continue;
      for (const Primitive& p : asset->meshes[static_cast<std::size_t>(node.mesh)].primitives) {
        for (std::uint32_t index : p.indices) {
          const glm::vec3 w =
              glm::vec3(world[static_cast<std::size_t>(n)] * glm::vec4(p.positions[index], 1.0f));
          face_lo = glm::min(face_lo, w);
          face_hi = glm::max(face_hi, w);
        }
      }
      continue;
    }
    const Skin& skin = asset->skins[static_cast<std::size_t>(node.skin)];
    for (const Primitive& p : asset->meshes[static_cast<std::size_t>(node.mesh)].primitives) {
      if (p.joints.empty()) continue;
      for (std::uint32_t index : p.indices) {
        int strongest = 0;
        for (int k = 1; k < 4; ++k) {
          if (p.joint_weights[index][k] > p.joint_weights[index][strongest]) strongest = k;
        }
        const int joint = skin.joints[p.joints[index][strongest]];
        if (!under_head[static_cast<std::size_t>(joint)]) continue;
        glm::mat4 m(0.0f);
        for (int k = 0; k < 4; ++k) {
          const auto j = static_cast<std::size_t>(p.joints[index][k]);
          m += p.joint_weights[index][k] *
               (world[static_cast<std::size_t>(skin.joints[j])] * skin.inverse_bind[j]);
        }
        const glm::vec3 w = glm::vec3(m * glm::vec4(p.positions[index], 1.0f));
        face_lo = glm::min(face_lo, w);
        face_hi = glm::max(face_hi, w);
      }
    }
  }
  if (face_lo.x <= face_hi.x) {
    asset->face_min = face_lo;
    asset->face_max = face_hi;
  }
}

// The JSON and BIN chunks of a .glb (SplitGlb checks the container, so that a truncated or
// mislabelled file is reported as such), or the whole text of a .gltf as its JSON.
Result<GlbChunks> JsonAndBin(std::string_view bytes, const std::string& source, bool* binary) {
  *binary = bytes.size() >= 4 && bytes.substr(0, 4) == "glTF";
  if (*binary) return SplitGlb(bytes, source);
  return GlbChunks{bytes, {}};
}

}  // namespace

glm::mat4 Node::LocalMatrix() const {
  if (has_matrix) return matrix;
  return glm::translate(glm::mat4(1.0f), translation) * glm::mat4_cast(rotation) *
         glm::scale(glm::mat4(1.0f), scale);
}

std::string AvatarAsset::TargetLabel(int target) const {
  const int m = MeshOfTarget(target);
  if (m < 0) return "target" + std::to_string(target);
  const Mesh& mesh = meshes[static_cast<std::size_t>(m)];
  return mesh.name + "/" + mesh.target_names[static_cast<std::size_t>(target - mesh.first_target)];
}

int AvatarAsset::MeshOfTarget(int target) const {
  for (std::size_t m = 0; m < meshes.size(); ++m) {
    const int first = meshes[m].first_target;
    if (target >= first && target < first + static_cast<int>(meshes[m].target_names.size()))
      return static_cast<int>(m);
  }
  return -1;
}

int AvatarAsset::FindNode(std::string_view name) const {
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (nodes[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

std::span<const std::string_view> SupportedRequiredExtensions() { return kSupportedRequired; }

HeadRig FindHeadRig(const AvatarAsset& asset) {
  if (asset.vrm.head >= 0) return {asset.vrm.head, asset.vrm.neck};
  std::vector<bool> is_joint(asset.nodes.size(), false);
  for (const Skin& skin : asset.skins) {
    for (int j : skin.joints) is_joint[static_cast<std::size_t>(j)] = true;
  }
  auto bare = [](std::string name) {
    if (const std::size_t colon = name.rfind(':'); colon != std::string::npos)
      name = name.substr(colon + 1);
    if (const std::size_t underscore = name.rfind('_'); underscore != std::string::npos)
      name = name.substr(underscore + 1);
    std::transform(name.begin(), name.end(), name.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return name;
  };
  HeadRig rig;
  int neck1 = -1;
  for (std::size_t n = 0; n < asset.nodes.size(); ++n) {
    if (!is_joint[n]) continue;
    const std::string name = bare(asset.nodes[n].name);
    if (name == "head" && rig.head < 0) rig.head = static_cast<int>(n);
    if (name == "neck" && rig.neck < 0) rig.neck = static_cast<int>(n);
    if (name == "neck1" && neck1 < 0) neck1 = static_cast<int>(n);
  }
  if (rig.neck < 0) rig.neck = neck1;
  return rig;
}

const char* ExtensionUseName(ExtensionUse use) {
  switch (use) {
    case ExtensionUse::kUsed:
      return "used";
    case ExtensionUse::kApproximated:
      return "approximated";
    case ExtensionUse::kIgnored:
      return "ignored";
  }
  return "?";
}

std::string AvatarAsset::LoadReport() const {
  std::string out;
  for (const ExtensionReport& e : extensions) {
    out += e.name + (e.required ? " (required): " : ": ") + ExtensionUseName(e.use) + ", " +
           e.note + "\n";
  }
  if (extensions.empty()) out += "no extensions\n";
  for (const std::string& w : warnings) out += "warning: " + w + "\n";
  return out;
}

Result<AvatarAsset> ParseAvatarAsset(std::string_view bytes, const std::string& source,
                                     const std::filesystem::path& base_dir,
                                     const LoadOptions& options) {
  bool binary = false;
  Result<GlbChunks> chunks = JsonAndBin(bytes, source, &binary);
  if (!chunks.ok()) return chunks.status();
  const std::string_view json_text = chunks->json;
  // Checked before tinygltf sees the file: a required extension we lack is refused by name, and
  // meshopt-compressed buffer views are decoded into a core glTF that tinygltf can read.
  nlohmann::json json = nlohmann::json::parse(json_text.begin(), json_text.end(), nullptr, false);
  if (json.is_discarded() || !json.is_object()) {
    return Status::Error(source + ": not glTF: the " +
                         std::string(binary ? "GLB JSON chunk" : "file") + " is not a JSON object");
  }
  std::vector<std::string> required;
  if (auto it = json.find("extensionsRequired"); it != json.end() && it->is_array()) {
    std::string unsupported;
    for (const auto& name : *it) {
      const std::string extension = name.is_string() ? name.get<std::string>() : name.dump();
      required.push_back(extension);
      if (std::find(std::begin(kSupportedRequired), std::end(kSupportedRequired), extension) ==
          std::end(kSupportedRequired)) {
        unsupported += (unsupported.empty() ? "" : ", ") + extension;
      }
    }
    if (!unsupported.empty()) {
      std::string supported;
      for (std::string_view s : kSupportedRequired)
        supported += (supported.empty() ? "" : ", ") + std::string(s);
      return Status::Error(source + ": requires glTF extension(s) this reader does not support: " +
                           unsupported + " (supported: " + supported +
                           "; convert the file to core glTF 2.0, e.g. with gltf-transform)");
    }
  }
  const auto asset_entry = json.find("asset");
  if (asset_entry == json.end() || !asset_entry->is_object() || !asset_entry->contains("version"))
    return Status::Error(source + ": not glTF: no asset.version");
  if (const auto& version = (*asset_entry)["version"];
      !version.is_string() || version.get<std::string>().rfind("2.", 0) != 0) {
    return Status::Error(source + ": glTF asset.version " + version.dump() + ", expected \"2.x\"");
  }
  std::vector<std::string> used;
  if (auto it = json.find("extensionsUsed"); it != json.end() && it->is_array()) {
    for (const auto& name : *it)
      used.push_back(name.is_string() ? name.get<std::string>() : name.dump());
  }
  for (const std::string& name : required) {
    if (std::find(used.begin(), used.end(), name) == used.end()) used.push_back(name);
  }

  // EXT_meshopt_compression: the GLB's BIN chunk (if any) and the decoded views become a new GLB.
  const std::string_view bin = chunks->bin;
  int meshopt_views = 0;
  std::optional<std::string> new_bin;
  if (std::find(used.begin(), used.end(), "EXT_meshopt_compression") != used.end()) {
    Result<std::optional<std::string>> decoded =
        detail::DecodeMeshoptViews(&json, bin, base_dir, source, &meshopt_views);
    if (!decoded.ok()) return decoded.status();
    new_bin = std::move(*decoded);
  }
  bool changed = new_bin.has_value();
  if (std::find(used.begin(), used.end(), "KHR_draco_mesh_compression") != used.end())
    changed = detail::PointDracoIndicesAtTheirPayload(&json) || changed;
  // What tinygltf reads: the file as it is, or the JSON we changed (with its binary chunk).
  std::string rewritten;
  bool load_binary = binary;
  if (changed && (binary || new_bin)) {
    rewritten = PackGlb(json.dump(), new_bin ? std::string_view(*new_bin) : bin);
    load_binary = true;
  } else if (changed) {
    rewritten = json.dump();
  }
  const std::string_view to_load = changed ? std::string_view(rewritten) : bytes;

  tinygltf::TinyGLTF loader;
  loader.SetPreserveImageChannels(false);
  detail::ImageLoadLog image_log;
  image_log.decode = options.decode_images;
  loader.SetImageLoader(&detail::LoadImage, &image_log);
  tinygltf::Model model;
  std::string error, warning;
  const std::string base = base_dir.string();
  const bool loaded =
      load_binary
          ? loader.LoadBinaryFromMemory(&model, &error, &warning,
                                        reinterpret_cast<const unsigned char*>(to_load.data()),
                                        static_cast<unsigned int>(to_load.size()), base)
          : loader.LoadASCIIFromString(&model, &error, &warning, to_load.data(),
                                       static_cast<unsigned int>(to_load.size()), base);
  if (!warning.empty()) FACECAST_LOG_WARNING("%s: %s", source.c_str(), warning.c_str());
  if (!loaded) {
    while (!error.empty() && (error.back() == '\n' || error.back() == ' ')) error.pop_back();
    return Status::Error(source + ": malformed glTF: " +
                         (error.empty() ? std::string("tinygltf gave no reason") : error));
  }

  AvatarAsset asset;
  asset.source = source;
  Reader reader(model, source);
  Result<int> draco_primitives = DecodeDracoPrimitives(model, &reader);
  if (!draco_primitives.ok()) return draco_primitives.status();
  FACECAST_RETURN_IF_ERROR(ReadMaterialsAndImages(model, reader, options, image_log, &asset));
  FACECAST_RETURN_IF_ERROR(ReadMeshes(model, reader, &asset));
  FACECAST_RETURN_IF_ERROR(ReadNodesAndSkins(model, reader, &asset));
  FACECAST_RETURN_IF_ERROR(detail::ReadVrm(json, source, &asset));
  bool drawable = false;
  for (int n : asset.node_order)
    drawable = drawable || asset.nodes[static_cast<std::size_t>(n)].mesh >= 0;
  if (!drawable)
    return Status::Error(source + ": the scene has no node with a mesh: nothing to draw");
  ComputeBounds(&asset);

  // The load report: every extension the file lists, and what became of it.
  for (const std::string& name : used) {
    ExtensionReport report;
    report.name = name;
    report.required = std::find(required.begin(), required.end(), name) != required.end();
    report.note = "not known to this reader";
    for (const KnownExtension& known : kKnownExtensions) {
      if (known.name != name) continue;
      report.use = known.use;
      report.note = std::string(known.note);
    }
    if (name == "EXT_meshopt_compression")
      report.note += ": " + std::to_string(meshopt_views) + " bufferViews";
    if (name == "KHR_draco_mesh_compression")
      report.note += ": " + std::to_string(*draco_primitives) + " primitives";
    if (name == "EXT_texture_webp")
      report.note += ": " + std::to_string(image_log.webp_images) + " images";
    if ((name == "VRMC_vrm" && asset.vrm.version == VrmVersion::kVrm1) ||
        (name == "VRM" && asset.vrm.version == VrmVersion::kVrm0))
      report.note = detail::VrmSummary(asset.vrm);
    if (name == "VRMC_materials_mtoon")
      report.note += ": " + std::to_string(asset.vrm.mtoon_materials) + " materials";
    if (name == "KHR_texture_basisu")
      report.note += " (" + std::to_string(image_log.ktx2_images.size()) + " KTX2 images)";
    asset.extensions.push_back(std::move(report));
  }
  for (const std::string& line : asset.warnings)
    FACECAST_LOG_WARNING("%s: %s", source.c_str(), line.c_str());
  return asset;
}

Result<AvatarAsset> LoadAvatarAsset(const std::filesystem::path& path, const LoadOptions& options) {
  Result<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  std::filesystem::path base = path.parent_path();
  if (base.empty()) base = ".";
  return ParseAvatarAsset(*bytes, path.string(), std::filesystem::absolute(base), options);
}

}  // namespace facecast::gltf
