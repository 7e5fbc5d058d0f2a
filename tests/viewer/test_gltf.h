// Tiny glTF files that the viewer tests generate themselves (so that every number a test checks is
// known in advance): a builder for accessors, meshes and nodes, written as .gltf (data-URI buffer)
// or .glb, and a canned "face plane" avatar.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "facecast/gltf/glb.h"

namespace facecast::viewer::testing {

inline std::string Base64(const std::string& bytes) {
  static const char* kDigits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) |
                       (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    out +=
        {kDigits[(v >> 18) & 63], kDigits[(v >> 12) & 63], kDigits[(v >> 6) & 63], kDigits[v & 63]};
  }
  if (i + 1 == bytes.size()) {
    const unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    out += {kDigits[(v >> 18) & 63], kDigits[(v >> 12) & 63], '=', '='};
  } else if (i + 2 == bytes.size()) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) |
                       (static_cast<unsigned char>(bytes[i + 1]) << 8);
    out += {kDigits[(v >> 18) & 63], kDigits[(v >> 12) & 63], kDigits[(v >> 6) & 63], '='};
  }
  return out;
}

class GltfBuilder {
 public:
  using Json = nlohmann::json;
  GltfBuilder() {
    doc_ = {{"asset", {{"version", "2.0"}, {"generator", "facecast tests"}}},
            {"accessors", Json::array()},
            {"bufferViews", Json::array()},
            {"meshes", Json::array()},
            {"nodes", Json::array()},
            {"scenes", Json::array({Json{{"nodes", Json::array()}}})},
            {"scene", 0}};
  }
  Json& doc() { return doc_; }

  int AddFloats(const std::vector<float>& values, int components, const std::string& name = "") {
    const int view = AddView(values.data(), values.size() * 4);
    Json accessor = {{"bufferView", view},
                     {"componentType", 5126},
                     {"count", values.size() / static_cast<std::size_t>(components)},
                     {"type", components == 1   ? "SCALAR"
                              : components == 2 ? "VEC2"
                              : components == 3 ? "VEC3"
                              : components == 4 ? "VEC4"
                                                : "MAT4"}};
    if (components == 3) {
      glm::vec3 lo(1e30f), hi(-1e30f);
      for (std::size_t i = 0; i + 2 < values.size(); i += 3) {
        lo = glm::min(lo, glm::vec3(values[i], values[i + 1], values[i + 2]));
        hi = glm::max(hi, glm::vec3(values[i], values[i + 1], values[i + 2]));
      }
      accessor["min"] = {lo.x, lo.y, lo.z};
      accessor["max"] = {hi.x, hi.y, hi.z};
    }
    if (!name.empty()) accessor["name"] = name;
    doc_["accessors"].push_back(accessor);
    return static_cast<int>(doc_["accessors"].size()) - 1;
  }
  int AddVec3(const std::vector<glm::vec3>& values, const std::string& name = "") {
    std::vector<float> flat;
    for (const glm::vec3& v : values) flat.insert(flat.end(), {v.x, v.y, v.z});
    return AddFloats(flat, 3, name);
  }
  int AddIndices(const std::vector<std::uint32_t>& indices) {
    const int view = AddView(indices.data(), indices.size() * 4);
    doc_["accessors"].push_back({{"bufferView", view},
                                 {"componentType", 5125},
                                 {"count", indices.size()},
                                 {"type", "SCALAR"}});
    return static_cast<int>(doc_["accessors"].size()) - 1;
  }
  int AddJoints(const std::vector<std::uint16_t>& joints) {
    const int view = AddView(joints.data(), joints.size() * 2);
    doc_["accessors"].push_back({{"bufferView", view},
                                 {"componentType", 5123},
                                 {"count", joints.size() / 4},
                                 {"type", "VEC4"}});
    return static_cast<int>(doc_["accessors"].size()) - 1;
  }
  // Any accessor from raw little-endian bytes.
  int AddRaw(const void* data, std::size_t bytes, int component_type, const std::string& type,
             std::size_t count, bool normalized) {
    const int view = AddView(data, bytes);
    doc_["accessors"].push_back({{"bufferView", view},
                                 {"componentType", component_type},
                                 {"count", count},
                                 {"type", type},
                                 {"normalized", normalized}});
    return static_cast<int>(doc_["accessors"].size()) - 1;
  }
  int AddMesh(const Json& mesh) {
    doc_["meshes"].push_back(mesh);
    return static_cast<int>(doc_["meshes"].size()) - 1;
  }
  int AddNode(const Json& node, bool root) {
    doc_["nodes"].push_back(node);
    const int index = static_cast<int>(doc_["nodes"].size()) - 1;
    if (root) doc_["scenes"][0]["nodes"].push_back(index);
    return index;
  }
  int AddMaterial(const Json& material) {
    if (!doc_.contains("materials")) doc_["materials"] = Json::array();
    doc_["materials"].push_back(material);
    return static_cast<int>(doc_["materials"].size()) - 1;
  }
  // An image embedded as a data URI (bytes of a PNG) and a texture using it.
  int AddPngTexture(const std::string& png) {
    if (!doc_.contains("images")) doc_["images"] = Json::array(), doc_["textures"] = Json::array();
    doc_["images"].push_back({{"uri", "data:image/png;base64," + Base64(png)}});
    doc_["textures"].push_back({{"source", static_cast<int>(doc_["images"].size()) - 1}});
    return static_cast<int>(doc_["textures"].size()) - 1;
  }

  std::string ToGltf() const {
    Json doc = doc_;
    doc["buffers"] =
        Json::array({{{"byteLength", bin_.size()},
                      {"uri", "data:application/octet-stream;base64," + Base64(bin_)}}});
    return doc.dump(1);
  }
  std::string ToGlb() const {
    Json doc = doc_;
    doc["buffers"] = Json::array({{{"byteLength", bin_.size()}}});
    return facecast::gltf::PackGlb(doc.dump(), bin_);
  }

 private:
  int AddView(const void* data, std::size_t bytes) {
    while (bin_.size() % 4) bin_.push_back('\0');
    const std::size_t offset = bin_.size();
    bin_.append(static_cast<const char*>(data), bytes);
    doc_["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", offset}, {"byteLength", bytes}});
    return static_cast<int>(doc_["bufferViews"].size()) - 1;
  }
  Json doc_;
  std::string bin_;
};

// The "face plane": a root node "head" (translated by +0.5 y) holding node "face" with mesh "Face":
// a grid of kGrid x kGrid vertices over [-0.5, 0.5]^2 in the z = 0 plane (normals +z), red
// (base colour factor), with morph targets
//   0 "jawOpen"        every vertex with y < 0 moves down by 0.25 (its normal delta is zero)
//   1 "Face.eyeBlink_L" the top-left vertex moves right by 0.1
//   2 "MouthWide"      (no ARKit name) vertices with y < 0 move outward in x by 0.2 * x
// and mesh.weights [0, 0, 0.5]. In scene space the plane spans y in [0, 1] (the head's
// translation).
struct FacePlane {
  static constexpr int kGrid = 9;
  static std::vector<glm::vec3> Positions() {
    std::vector<glm::vec3> p;
    for (int j = 0; j < kGrid; ++j) {
      for (int i = 0; i < kGrid; ++i)
        p.emplace_back(-0.5f + i / float(kGrid - 1), -0.5f + j / float(kGrid - 1), 0.0f);
    }
    return p;
  }
  static std::vector<std::uint32_t> Indices() {
    std::vector<std::uint32_t> indices;
    for (int j = 0; j + 1 < kGrid; ++j) {
      for (int i = 0; i + 1 < kGrid; ++i) {
        const std::uint32_t a = j * kGrid + i, b = a + 1, c = a + kGrid, d = c + 1;
        indices.insert(indices.end(), {a, b, d, a, d, c});
      }
    }
    return indices;
  }
  static std::vector<glm::vec3> JawDelta() {
    std::vector<glm::vec3> d;
    for (const glm::vec3& p : Positions()) d.emplace_back(0.0f, p.y < 0.0f ? -0.25f : 0.0f, 0.0f);
    return d;
  }
  static std::vector<glm::vec3> BlinkDelta() {
    std::vector<glm::vec3> d(Positions().size(), glm::vec3(0.0f));
    d[(kGrid - 1) * kGrid] = glm::vec3(0.1f, 0.0f, 0.0f);
    return d;
  }
  static std::vector<glm::vec3> WideDelta() {
    std::vector<glm::vec3> d;
    for (const glm::vec3& p : Positions())
      d.emplace_back(p.y < 0.0f ? 0.2f * p.x : 0.0f, 0.0f, 0.0f);
    return d;
  }

  // extra(builder, doc) may modify the document before it is written.
  static GltfBuilder Build(bool with_normals = true, const std::string& texture_png = "") {
    GltfBuilder b;
    const std::vector<glm::vec3> normals(Positions().size(), glm::vec3(0.0f, 0.0f, 1.0f));
    const std::vector<glm::vec3> zero(Positions().size(), glm::vec3(0.0f));
    nlohmann::json attributes = {{"POSITION", b.AddVec3(Positions())}};
    if (with_normals) attributes["NORMAL"] = b.AddVec3(normals);
    nlohmann::json material = {
        {"name", "skin"}, {"pbrMetallicRoughness", {{"baseColorFactor", {0.9, 0.1, 0.1, 1.0}}}}};
    if (!texture_png.empty()) {
      std::vector<float> uv;
      for (const glm::vec3& p : Positions()) uv.insert(uv.end(), {p.x + 0.5f, 0.5f - p.y});
      attributes["TEXCOORD_0"] = b.AddFloats(uv, 2);
      material["pbrMetallicRoughness"]["baseColorFactor"] = {1.0, 1.0, 1.0, 1.0};
      material["pbrMetallicRoughness"]["baseColorTexture"] = {
          {"index", b.AddPngTexture(texture_png)}};
    }
    const int material_index = b.AddMaterial(material);
    nlohmann::json targets = nlohmann::json::array();
    targets.push_back(
        {{"POSITION", b.AddVec3(JawDelta(), "jaw accessor")}, {"NORMAL", b.AddVec3(zero)}});
    targets.push_back({{"POSITION", b.AddVec3(BlinkDelta())}});
    targets.push_back({{"POSITION", b.AddVec3(WideDelta())}});
    const int mesh =
        b.AddMesh({{"name", "Face"},
                   {"primitives",
                    {{{"attributes", attributes},
                      {"indices", b.AddIndices(Indices())},
                      {"material", material_index},
                      {"targets", targets}}}},
                   {"weights", {0.0, 0.0, 0.5}},
                   {"extras", {{"targetNames", {"jawOpen", "Face.eyeBlink_L", "MouthWide"}}}}});
    const int face = b.AddNode({{"name", "face"}, {"mesh", mesh}}, false);
    b.AddNode({{"name", "head"}, {"translation", {0.0, 0.5, 0.0}}, {"children", {face}}}, true);
    return b;
  }
};

inline std::filesystem::path WriteTemp(const std::string& name, const std::string& bytes) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("facecast_viewer_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = dir / name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

// A minimal skinned full body in the Mixamo naming: Hips (y 1.0) -> Spine (1.2) -> Neck (1.45) ->
// Head (1.55), one skin over the four; a body quad (x +-0.2, y 0.2..1.4, weighted to Spine) and a
// head quad (x +-0.1, y 1.5..1.75, z 0.1, weighted to Head), facing +z. Bind pose = rest pose.
struct RiggedBody {
  static constexpr float kJointY[4] = {1.0f, 1.2f, 1.45f, 1.55f};
  static std::vector<glm::vec3> Positions() {
    return {{-0.2f, 0.2f, 0.0f}, {0.2f, 0.2f, 0.0f}, {0.2f, 1.4f, 0.0f},  {-0.2f, 1.4f, 0.0f},
            {-0.1f, 1.5f, 0.1f}, {0.1f, 1.5f, 0.1f}, {0.1f, 1.75f, 0.1f}, {-0.1f, 1.75f, 0.1f}};
  }
  static bool IsHead(std::size_t vertex) { return vertex >= 4; }
  static GltfBuilder Build(const std::string& prefix = "mixamorig:") {
    GltfBuilder b;
    const int position = b.AddVec3(Positions());
    const int indices = b.AddIndices({0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7});
    std::vector<std::uint16_t> joints;
    std::vector<float> weights;
    for (std::size_t v = 0; v < 8; ++v) {
      joints.insert(joints.end(), {static_cast<std::uint16_t>(IsHead(v) ? 3 : 1), 0, 0, 0});
      weights.insert(weights.end(), {1.0f, 0.0f, 0.0f, 0.0f});
    }
    const int joint_accessor = b.AddJoints(joints);
    const int weight_accessor = b.AddFloats(weights, 4);
    b.doc()["materials"] = {
        {{"pbrMetallicRoughness", {{"baseColorFactor", {0.2, 0.5, 0.9, 1.0}}}}}};
    const int mesh = b.AddMesh({{"name", "Body"},
                                {"primitives",
                                 {{{"attributes",
                                    {{"POSITION", position},
                                     {"JOINTS_0", joint_accessor},
                                     {"WEIGHTS_0", weight_accessor}}},
                                   {"indices", indices},
                                   {"material", 0}}}}});
    const int head =
        b.AddNode({{"name", prefix + "Head"}, {"translation", {0.0, 0.1, 0.0}}}, false);
    const int neck = b.AddNode(
        {{"name", prefix + "Neck"}, {"translation", {0.0, 0.25, 0.0}}, {"children", {head}}},
        false);
    const int spine = b.AddNode(
        {{"name", prefix + "Spine"}, {"translation", {0.0, 0.2, 0.0}}, {"children", {neck}}},
        false);
    const int hips = b.AddNode(
        {{"name", prefix + "Hips"}, {"translation", {0.0, 1.0, 0.0}}, {"children", {spine}}}, true);
    // Joints [Hips, Spine, Neck, Head]; inverse bind = translation by -(joint height).
    std::vector<float> ibm;
    for (float y : kJointY) {
      const glm::mat4 m = glm::translate(glm::mat4(1.0f), glm::vec3(0.0f, -y, 0.0f));
      ibm.insert(ibm.end(), &m[0][0], &m[0][0] + 16);
    }
    b.doc()["skins"] = {{{"name", "Armature"},
                         {"joints", {hips, spine, neck, head}},
                         {"inverseBindMatrices", b.AddFloats(ibm, 16)}}};
    b.AddNode({{"name", "Body"}, {"mesh", mesh}, {"skin", 0}}, true);
    return b;
  }
};

}  // namespace facecast::viewer::testing
