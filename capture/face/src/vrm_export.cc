// VRM 0.x / 1.0 versions of a GLB avatar (vrm_export.h): a humanoid, a skin by height, preset and
// perfect-sync expressions, MToon materials. Works on the GLB's JSON and binary chunk, so it
// follows whatever geometry the avatar writer produces.
#include "facecast/capture/face/vrm_export.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "facecast/gltf/glb.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/files.h"

namespace facecast::capture::face {
namespace {

using Json = nlohmann::json;

constexpr VrmPresetBind kPresetBinds[] = {
    {"aa", {"jawOpen"}, {1.0f}},
    {"ih", {"mouthStretchLeft", "mouthStretchRight", "jawOpen"}, {1.0f, 1.0f, 0.2f}},
    {"ou", {"mouthPucker", "jawOpen"}, {1.0f, 0.1f}},
    {"ee",
     {"mouthUpperUpLeft", "mouthUpperUpRight", "mouthLowerDownLeft", "mouthLowerDownRight",
      "mouthStretchLeft", "mouthStretchRight"},
     {0.6f, 0.6f, 0.6f, 0.6f, 0.3f, 0.3f}},
    {"oh", {"mouthFunnel", "jawOpen"}, {1.0f, 0.3f}},
    {"happy",
     {"mouthSmileLeft", "mouthSmileRight", "cheekSquintLeft", "cheekSquintRight"},
     {1.0f, 1.0f, 0.5f, 0.5f}},
    {"angry",
     {"browDownLeft", "browDownRight", "mouthFrownLeft", "mouthFrownRight"},
     {1.0f, 1.0f, 0.3f, 0.3f}},
    {"sad", {"mouthFrownLeft", "mouthFrownRight", "browInnerUp"}, {1.0f, 1.0f, 0.8f}},
    {"relaxed",
     {"mouthSmileLeft", "mouthSmileRight", "cheekSquintLeft", "cheekSquintRight"},
     {0.4f, 0.4f, 0.3f, 0.3f}},
    {"surprised",
     {"browInnerUp", "browOuterUpLeft", "browOuterUpRight", "jawOpen"},
     {1.0f, 1.0f, 1.0f, 0.3f}},
    {"blink", {"eyeBlinkLeft", "eyeBlinkRight"}, {1.0f, 1.0f}},
    {"blinkLeft", {"eyeBlinkLeft"}, {1.0f}},
    {"blinkRight", {"eyeBlinkRight"}, {1.0f}},
    {"lookUp", {"eyeLookUpLeft", "eyeLookUpRight"}, {1.0f, 1.0f}},
    {"lookDown", {"eyeLookDownLeft", "eyeLookDownRight"}, {1.0f, 1.0f}},
    {"lookLeft", {"eyeLookOutLeft", "eyeLookInRight"}, {1.0f, 1.0f}},
    {"lookRight", {"eyeLookInLeft", "eyeLookOutRight"}, {1.0f, 1.0f}},
};

// VRM 0.x's group name and presetName for a 1.0 preset ("surprised" has none in 0.x: a custom
// group).
struct Vrm0Name {
  std::string_view preset, name, preset_name;
};
constexpr Vrm0Name kVrm0Names[] = {
    {"aa", "A", "a"},
    {"ih", "I", "i"},
    {"ou", "U", "u"},
    {"ee", "E", "e"},
    {"oh", "O", "o"},
    {"happy", "Joy", "joy"},
    {"angry", "Angry", "angry"},
    {"sad", "Sorrow", "sorrow"},
    {"relaxed", "Fun", "fun"},
    {"surprised", "Surprised", "unknown"},
    {"blink", "Blink", "blink"},
    {"blinkLeft", "Blink_L", "blink_l"},
    {"blinkRight", "Blink_R", "blink_r"},
    {"lookUp", "LookUp", "lookup"},
    {"lookDown", "LookDown", "lookdown"},
    {"lookLeft", "LookLeft", "lookleft"},
    {"lookRight", "LookRight", "lookright"},
    {"neutral", "Neutral", "neutral"},
};

// Joints of the skin, in this order; positions relative to the head joint's.
enum Joint { kHips, kSpine, kChest, kNeck, kHead, kJointCount };
constexpr const char* kJointBones[kJointCount] = {"hips", "spine", "chest", "neck", "head"};
constexpr const char* kJointNames[kJointCount] = {"J_Hips", "J_Spine", "J_Chest", "J_Neck",
                                                  "J_Head"};
constexpr float kNeckBelowHead = 0.07f;  // Metres: head joint (skull base) to neck joint (C7).
constexpr float kChestBelowNeck = 0.12f;
constexpr float kSpineBelowChest = 0.12f;
constexpr float kHipsBelowSpine = 0.12f;
constexpr float kNeckSkin = 0.03f;  // Below the neck joint, the skin blends to the chest over this.
constexpr float kNominalHeadWidth = 0.15f;  // The head the distances above are for.

float Smooth(float t) {
  t = std::clamp(t, 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

class Glb {
 public:
  Glb(Json j, std::string b) : json(std::move(j)), bin(std::move(b)) {}
  Glb(Glb&&) noexcept = default;
  Glb& operator=(Glb&&) noexcept = default;
  Glb(const Glb&) = delete;
  Glb& operator=(const Glb&) = delete;

  static Result<Glb> Parse(std::string_view bytes) {
    Result<facecast::gltf::GlbChunks> chunks = facecast::gltf::SplitGlb(bytes, "vrm export");
    if (!chunks.ok()) return chunks.status();
    Json json = Json::parse(chunks->json, nullptr, false);
    if (json.is_discarded()) return Status::Error("vrm export: the GLB's JSON does not parse");
    return Glb(std::move(json), std::string(chunks->bin));
  }

  std::string Serialise() const { return facecast::gltf::PackGlb(json.dump(), bin); }

  // The float elements of a float accessor (tightly packed or strided), as a pointer per element.
  // The elements of a float bufferView range, as a pointer per element (into `bin`).
  Result<std::vector<float*>> ViewFloats(std::size_t view_index, std::size_t byte_offset,
                                         std::size_t count, int components, int accessor) {
    const Json& view = json["bufferViews"][view_index];
    const std::size_t stride = view.value("byteStride", static_cast<std::size_t>(components) * 4);
    const std::size_t offset = view.value("byteOffset", std::size_t{0}) + byte_offset;
    if (count > 0 &&
        offset + (count - 1) * stride + static_cast<std::size_t>(components) * 4 > bin.size())
      return Status::Error("vrm export: accessor " + std::to_string(accessor) +
                           " runs past the BIN chunk");
    std::vector<float*> out(count);
    for (std::size_t i = 0; i < count; ++i)
      out[i] = reinterpret_cast<float*>(bin.data() + offset + i * stride);
    return out;
  }

  // A plain float accessor's elements in place (no sparse part).
  Result<std::vector<float*>> Floats(int accessor, int components) {
    const Json& a = json["accessors"][static_cast<std::size_t>(accessor)];
    if (a.value("componentType", 0) != 5126 || a.contains("sparse") || !a.contains("bufferView"))
      return Status::Error("vrm export: accessor " + std::to_string(accessor) +
                           " is not a plain float accessor");
    return ViewFloats(a["bufferView"].get<std::size_t>(), a.value("byteOffset", std::size_t{0}),
                      a["count"].get<std::size_t>(), components, accessor);
  }

  // Every element's place in `bin` that holds a value of a float VEC3 accessor, dense or sparse
  // (a sparse accessor's dense part, if any, and its sparse values); what a flip must touch.
  Result<std::vector<float*>> AllStoredVec3(int accessor) {
    const Json& a = json["accessors"][static_cast<std::size_t>(accessor)];
    if (a.value("componentType", 0) != 5126)
      return Status::Error("vrm export: accessor " + std::to_string(accessor) + " is not float");
    std::vector<float*> out;
    if (a.contains("bufferView")) {
      Result<std::vector<float*>> dense =
          ViewFloats(a["bufferView"].get<std::size_t>(), a.value("byteOffset", std::size_t{0}),
                     a["count"].get<std::size_t>(), 3, accessor);
      if (!dense.ok()) return dense.status();
      out = std::move(dense).value();
    }
    if (a.contains("sparse")) {
      const Json& values = a["sparse"]["values"];
      Result<std::vector<float*>> sparse = ViewFloats(
          values["bufferView"].get<std::size_t>(), values.value("byteOffset", std::size_t{0}),
          a["sparse"]["count"].get<std::size_t>(), 3, accessor);
      if (!sparse.ok()) return sparse.status();
      out.insert(out.end(), sparse->begin(), sparse->end());
    }
    return out;
  }

  // A float VEC3 accessor's values, sparse ones applied.
  Result<std::vector<Eigen::Vector3f>> Vec3(int accessor) {
    const Json& a = json["accessors"][static_cast<std::size_t>(accessor)];
    const std::size_t count = a["count"].get<std::size_t>();
    std::vector<Eigen::Vector3f> out(count, Eigen::Vector3f::Zero());
    if (a.contains("bufferView")) {
      Result<std::vector<float*>> dense = Floats(accessor, 3);
      if (!a.contains("sparse") && !dense.ok()) return dense.status();
      if (!a.contains("sparse")) {
        for (std::size_t i = 0; i < count; ++i)
          out[i] = Eigen::Vector3f((*dense)[i][0], (*dense)[i][1], (*dense)[i][2]);
        return out;
      }
      Result<std::vector<float*>> base =
          ViewFloats(a["bufferView"].get<std::size_t>(), a.value("byteOffset", std::size_t{0}),
                     count, 3, accessor);
      if (!base.ok()) return base.status();
      for (std::size_t i = 0; i < count; ++i)
        out[i] = Eigen::Vector3f((*base)[i][0], (*base)[i][1], (*base)[i][2]);
    }
    if (a.contains("sparse")) {
      const Json& sparse = a["sparse"];
      const std::size_t n = sparse["count"].get<std::size_t>();
      Result<std::vector<float*>> values =
          ViewFloats(sparse["values"]["bufferView"].get<std::size_t>(),
                     sparse["values"].value("byteOffset", std::size_t{0}), n, 3, accessor);
      if (!values.ok()) return values.status();
      const Json& indices = sparse["indices"];
      const int type = indices.value("componentType", 5125);
      const int size = type == 5121 ? 1 : type == 5123 ? 2 : 4;
      const Json& view = json["bufferViews"][indices["bufferView"].get<std::size_t>()];
      const std::size_t at =
          view.value("byteOffset", std::size_t{0}) + indices.value("byteOffset", std::size_t{0});
      if (at + n * static_cast<std::size_t>(size) > bin.size())
        return Status::Error("vrm export: accessor " + std::to_string(accessor) +
                             " sparse indices run past the BIN chunk");
      for (std::size_t i = 0; i < n; ++i) {
        std::uint32_t index = 0;
        std::memcpy(&index, bin.data() + at + i * static_cast<std::size_t>(size),
                    static_cast<std::size_t>(size));
        if (index >= count)
          return Status::Error("vrm export: accessor " + std::to_string(accessor) +
                               " sparse index out of range");
        out[index] = Eigen::Vector3f((*values)[i][0], (*values)[i][1], (*values)[i][2]);
      }
    }
    return out;
  }

  int AddAccessor(const void* data, std::size_t bytes, int component_type, const char* type,
                  std::size_t count) {
    while (bin.size() % 4 != 0) bin.push_back('\0');
    json["bufferViews"].push_back(
        {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}});
    bin.append(static_cast<const char*>(data), bytes);
    json["accessors"].push_back({{"bufferView", json["bufferViews"].size() - 1},
                                 {"componentType", component_type},
                                 {"count", count},
                                 {"type", type}});
    json["buffers"][0]["byteLength"] = bin.size();
    return static_cast<int>(json["accessors"].size()) - 1;
  }
  int AddVec3(const std::vector<Eigen::Vector3f>& v, bool min_max) {
    const int index = AddAccessor(v.data(), v.size() * 12, 5126, "VEC3", v.size());
    if (min_max && !v.empty()) {
      Eigen::Vector3f lo = v[0], hi = v[0];
      for (const auto& p : v) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
      json["accessors"][static_cast<std::size_t>(index)]["min"] = {lo.x(), lo.y(), lo.z()};
      json["accessors"][static_cast<std::size_t>(index)]["max"] = {hi.x(), hi.y(), hi.z()};
    }
    return index;
  }

  Json json;
  std::string bin;
};

Eigen::Matrix4f LocalMatrix(const Json& node) {
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  if (node.contains("matrix")) {
    for (int k = 0; k < 16; ++k) m.data()[k] = node["matrix"][static_cast<std::size_t>(k)];
    return m;
  }
  Eigen::Affine3f a = Eigen::Affine3f::Identity();
  if (node.contains("translation"))
    a.translate(
        Eigen::Vector3f(node["translation"][0], node["translation"][1], node["translation"][2]));
  if (node.contains("rotation"))
    a.rotate(Eigen::Quaternionf(node["rotation"][3], node["rotation"][0], node["rotation"][1],
                                node["rotation"][2]));
  if (node.contains("scale"))
    a.scale(Eigen::Vector3f(node["scale"][0], node["scale"][1], node["scale"][2]));
  return a.matrix();
}

// A box of `lo`..`hi` as 24 vertices (flat normals) and 12 triangles, counter-clockwise outside.
void AddBox(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi,
            std::vector<Eigen::Vector3f>* positions, std::vector<Eigen::Vector3f>* normals,
            std::vector<std::uint32_t>* indices) {
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[axis] = side ? 1.0f : -1.0f;
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      const auto first = static_cast<std::uint32_t>(positions->size());
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector3f p;
        p[axis] = side ? hi[axis] : lo[axis];
        p[u] = (k == 1 || k == 2) ? hi[u] : lo[u];
        p[v] = (k >= 2) ? hi[v] : lo[v];
        positions->push_back(p);
        normals->push_back(n);
      }
      // (u, v) is right-handed about +axis: counter-clockwise seen from +axis.
      if (side)
        indices->insert(indices->end(), {first, first + 1, first + 2, first, first + 2, first + 3});
      else
        indices->insert(indices->end(), {first, first + 2, first + 1, first, first + 3, first + 2});
    }
  }
}

}  // namespace

std::span<const VrmPresetBind> VrmPresetBinds() { return kPresetBinds; }

Result<std::string> ConvertGlbToVrm(std::string_view bytes, const VrmExportOptions& options) {
  if (options.version != 0 && options.version != 1)
    return Status::Error("vrm export: version must be 0 (VRM 0.x) or 1 (VRM 1.0), got " +
                         std::to_string(options.version));
  Result<Glb> parsed = Glb::Parse(bytes);
  if (!parsed.ok()) return parsed.status();
  Glb glb = std::move(parsed).value();
  Json& doc = glb.json;
  if (!doc.contains("buffers") || doc["buffers"].size() != 1)
    return Status::Error("vrm export: expected one buffer (the GLB's BIN chunk)");
  const int scene = doc.value("scene", 0);
  Json& roots = doc["scenes"][static_cast<std::size_t>(scene)]["nodes"];

  // Every node's world matrix (the scene's hierarchy), for the face's landmarks in scene space.
  const std::size_t node_count = doc["nodes"].size();
  std::vector<Eigen::Matrix4f> world(node_count, Eigen::Matrix4f::Identity());
  std::vector<bool> seen(node_count, false);
  std::vector<int> face_nodes;
  {
    std::vector<std::pair<std::size_t, Eigen::Matrix4f>> stack;
    for (const Json& r : roots)
      stack.emplace_back(r.get<std::size_t>(), Eigen::Matrix4f::Identity());
    while (!stack.empty()) {
      auto [n, parent] = stack.back();
      stack.pop_back();
      if (n >= node_count || seen[n])
        return Status::Error("vrm export: the node hierarchy is not a tree");
      seen[n] = true;
      world[n] = parent * LocalMatrix(doc["nodes"][n]);
      if (doc["nodes"][n].contains("children")) {
        for (const Json& c : doc["nodes"][n]["children"])
          stack.emplace_back(c.get<std::size_t>(), world[n]);
      }
    }
  }

  // An avatar that comes rigged (the project's have a chest -> neck -> head rig) in its bind pose
  // gets this rig instead: every mesh node becomes a scene root where it stands (a skinned one at
  // the identity: its vertices are in scene space in the bind pose), the old skins and joint
  // attributes go, and the rig below is built as for an unrigged head.
  if (doc.contains("skins") && !doc["skins"].empty()) {
    for (const Json& skin : doc["skins"]) {
      if (!skin.contains("joints")) continue;
      std::vector<float*> ibm;
      if (skin.contains("inverseBindMatrices")) {
        Result<std::vector<float*>> read = glb.Floats(skin["inverseBindMatrices"], 16);
        if (!read.ok()) return read.status();
        ibm = std::move(read).value();
      }
      for (std::size_t j = 0; j < skin["joints"].size(); ++j) {
        const auto joint = skin["joints"][j].get<std::size_t>();
        if (joint >= node_count) return Status::Error("vrm export: a skin joint does not exist");
        Eigen::Matrix4f inverse_bind = Eigen::Matrix4f::Identity();
        if (j < ibm.size()) inverse_bind = Eigen::Map<const Eigen::Matrix4f>(ibm[j]);
        if (!(world[joint] * inverse_bind).isIdentity(1e-4f))
          return Status::Error(
              "vrm export: the avatar is skinned in a pose other than its bind pose (joint '" +
              doc["nodes"][joint].value("name", std::to_string(joint)) + "')");
      }
    }
    Json flat = Json::array();
    for (std::size_t n = 0; n < node_count; ++n) {
      Json& node = doc["nodes"][n];
      node.erase("children");
      if (!node.contains("mesh") || !seen[n]) continue;
      const bool skinned = node.contains("skin");
      for (const char* key : {"translation", "rotation", "scale", "matrix", "skin"})
        node.erase(key);
      if (!skinned && !world[n].isIdentity(1e-6f))
        node["matrix"] = std::vector<float>(world[n].data(), world[n].data() + 16);
      if (skinned) world[n].setIdentity();
      flat.push_back(n);
    }
    for (Json& mesh : doc["meshes"]) {
      for (Json& primitive : mesh["primitives"]) {
        for (const char* key : {"JOINTS_0", "WEIGHTS_0", "JOINTS_1", "WEIGHTS_1"})
          primitive["attributes"].erase(key);
      }
    }
    doc.erase("skins");
    roots = flat;
  }

  // The face: the mesh whose targets name jawOpen (any ARKit spelling); its chin is the lowest
  // vertex the jaw moves, in scene space.
  int face_mesh = -1;
  std::vector<std::string> face_targets;
  std::size_t jaw_index = 0;
  for (std::size_t m = 0; m < doc["meshes"].size() && face_mesh < 0; ++m) {
    const Json& mesh = doc["meshes"][m];
    if (!mesh.contains("extras") || !mesh["extras"].contains("targetNames")) continue;
    const auto names = mesh["extras"]["targetNames"].get<std::vector<std::string>>();
    for (std::size_t t = 0; t < names.size(); ++t) {
      if (CanonicalArkitName(names[t]) != std::optional<std::string_view>("jawOpen")) continue;
      face_mesh = static_cast<int>(m);
      face_targets = names;
      jaw_index = t;
      break;
    }
  }
  if (face_mesh < 0)
    return Status::Error("vrm export: no mesh with a jawOpen morph target (extras.targetNames)");
  int face_node = -1;
  for (std::size_t n = 0; n < node_count && face_node < 0; ++n) {
    if (doc["nodes"][n].value("mesh", -1) == face_mesh) face_node = static_cast<int>(n);
  }
  if (face_node < 0) return Status::Error("vrm export: no node shows the face mesh");
  const Eigen::Matrix4f& face_world = world[static_cast<std::size_t>(face_node)];
  const Json& face_primitive = doc["meshes"][static_cast<std::size_t>(face_mesh)]["primitives"][0];
  Result<std::vector<float*>> face_positions =
      glb.Floats(face_primitive["attributes"]["POSITION"], 3);
  if (!face_positions.ok()) return face_positions.status();
  Result<std::vector<Eigen::Vector3f>> jaw =
      glb.Vec3(face_primitive["targets"][jaw_index]["POSITION"]);
  if (!jaw.ok()) return jaw.status();
  if (jaw->size() != face_positions->size())
    return Status::Error("vrm export: the jawOpen target's count differs from the face's");
  const Eigen::Matrix3f face_linear = face_world.block<3, 3>(0, 0);
  float largest = 0.0f;
  for (const Eigen::Vector3f& d : *jaw) largest = std::max(largest, (face_linear * d).norm());
  float chin = std::numeric_limits<float>::max();
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (std::size_t v = 0; v < face_positions->size(); ++v) {
    const float* p = (*face_positions)[v];
    const Eigen::Vector3f& d = (*jaw)[v];
    const Eigen::Vector3f w = (face_world * Eigen::Vector4f(p[0], p[1], p[2], 1.0f)).head<3>();
    if ((face_linear * d).norm() > 0.3f * largest) chin = std::min(chin, w.y());
    lo = lo.cwiseMin(w);
    hi = hi.cwiseMax(w);
  }
  // Every distance below is for a head of kNominalHeadWidth; a head in other units (a scan in
  // centimetres) gets the skeleton of its own size.
  const float k = hi.x() > lo.x() ? (hi.x() - lo.x()) / kNominalHeadWidth : 1.0f;
  const Eigen::Vector3f head(0.5f * (lo.x() + hi.x()), chin + 0.03f * k,
                             0.5f * (lo.z() + hi.z()) - 0.02f * k);
  Eigen::Vector3f joint_at[kJointCount];
  joint_at[kHead] = head;
  joint_at[kNeck] = head - k * Eigen::Vector3f(0.0f, kNeckBelowHead, 0.01f);
  joint_at[kChest] = joint_at[kNeck] - k * Eigen::Vector3f(0.0f, kChestBelowNeck, 0.0f);
  joint_at[kSpine] = joint_at[kChest] - k * Eigen::Vector3f(0.0f, kSpineBelowChest, 0.0f);
  joint_at[kHips] = joint_at[kSpine] - k * Eigen::Vector3f(0.0f, kHipsBelowSpine, 0.0f);
  const float cut = chin - 0.005f * k;  // Above: the head's alone.
  const float neck_skin = kNeckSkin * k;

  // Height weights: head above the chin, blending to the neck at the neck joint, then the chest.
  auto weigh = [&](float y, std::array<std::uint16_t, 4>* joints, std::array<float, 4>* weights) {
    *joints = {kHead, kNeck, kChest, 0};
    *weights = {0.0f, 0.0f, 0.0f, 0.0f};
    const float neck_y = joint_at[kNeck].y();
    if (y >= cut) {
      (*weights)[0] = 1.0f;
    } else if (y >= neck_y) {
      (*weights)[0] = Smooth((y - neck_y) / (cut - neck_y));
      (*weights)[1] = 1.0f - (*weights)[0];
    } else {
      // The neck's own skin ends a little below its joint; shoulders and chest stay with the chest.
      (*weights)[1] = Smooth((y - (neck_y - neck_skin)) / neck_skin);
      (*weights)[2] = 1.0f - (*weights)[1];
    }
  };

  // VRM 0.x faces -z: everything turned half a turn about +y.
  const bool turn = options.version == 0;
  auto turned = [turn](Eigen::Vector3f p) {
    return turn ? Eigen::Vector3f(-p.x(), p.y(), -p.z()) : p;
  };
  std::set<int> flipped;
  std::set<const float*> flipped_at;  // Views shared by accessors are turned once.
  auto flip_accessor = [&](int accessor) -> Status {
    if (!turn || !flipped.insert(accessor).second) return Status::Ok();
    Result<std::vector<float*>> values = glb.AllStoredVec3(accessor);
    if (!values.ok()) return values.status();
    for (float* p : *values) {
      if (flipped_at.insert(p).second) p[0] = -p[0], p[2] = -p[2];
    }
    Json& a = doc["accessors"][static_cast<std::size_t>(accessor)];
    if (a.contains("min") && a.contains("max")) {
      const Json lo_j = a["min"], hi_j = a["max"];
      a["min"] = {-hi_j[0].get<float>(), lo_j[1], -hi_j[2].get<float>()};
      a["max"] = {-lo_j[0].get<float>(), hi_j[1], -lo_j[2].get<float>()};
    }
    return Status::Ok();
  };

  // The skeleton: hips at the scene root, each joint a child of the one before; limbs as bones
  // without geometry so the humanoid has every bone VRM requires.
  const int first_joint = static_cast<int>(doc["nodes"].size());
  for (int j = 0; j < kJointCount; ++j) {
    const Eigen::Vector3f local =
        turned(j == kHips ? joint_at[j] : Eigen::Vector3f(joint_at[j] - joint_at[j - 1]));
    Json node = {{"name", kJointNames[j]}, {"translation", {local.x(), local.y(), local.z()}}};
    if (j + 1 < kJointCount) node["children"] = Json::array({first_joint + j + 1});
    doc["nodes"].push_back(node);
  }
  std::vector<std::pair<std::string, int>> bones;
  bones.reserve(kJointCount + 12);
  for (int j = 0; j < kJointCount; ++j) bones.emplace_back(kJointBones[j], first_joint + j);
  auto add_limb = [&](int parent,
                      const std::vector<std::pair<std::string, Eigen::Vector3f>>& chain) {
    for (const auto& [bone, offset] : chain) {
      const Eigen::Vector3f t = turned(offset);
      const int index = static_cast<int>(doc["nodes"].size());
      doc["nodes"].push_back({{"name", "J_" + bone}, {"translation", {t.x(), t.y(), t.z()}}});
      Json& p = doc["nodes"][static_cast<std::size_t>(parent)];
      if (!p.contains("children")) p["children"] = Json::array();
      p["children"].push_back(index);
      bones.emplace_back(bone, index);
      parent = index;
    }
  };
  for (const int side : {1, -1}) {  // +x is the avatar's left.
    const std::string s = side > 0 ? "left" : "right";
    const float x = static_cast<float>(side);
    add_limb(first_joint + kChest, {{s + "UpperArm", k * Eigen::Vector3f(0.17f * x, 0.08f, 0.0f)},
                                    {s + "LowerArm", k * Eigen::Vector3f(0.26f * x, 0.0f, 0.0f)},
                                    {s + "Hand", k * Eigen::Vector3f(0.24f * x, 0.0f, 0.0f)}});
    add_limb(first_joint + kHips, {{s + "UpperLeg", k * Eigen::Vector3f(0.09f * x, -0.05f, 0.0f)},
                                   {s + "LowerLeg", k * Eigen::Vector3f(0.0f, -0.42f, 0.0f)},
                                   {s + "Foot", k * Eigen::Vector3f(0.0f, -0.40f, 0.0f)}});
  }
  std::vector<float> inverse_bind;
  for (int j = 0; j < kJointCount; ++j) {
    const Eigen::Vector3f p = turned(joint_at[j]);
    Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
    m.block<3, 1>(0, 3) = -p;
    inverse_bind.insert(inverse_bind.end(), m.data(), m.data() + 16);
  }
  const int ibm =
      glb.AddAccessor(inverse_bind.data(), inverse_bind.size() * 4, 5126, "MAT4", kJointCount);
  Json joints = Json::array();
  for (int j = 0; j < kJointCount; ++j) joints.push_back(first_joint + j);
  doc["skins"] =
      Json::array({Json{{"name", "Humanoid"}, {"joints", joints}, {"inverseBindMatrices", ibm}}});

  // The scene's mesh nodes: a root with a mesh, no transform and no children is skinned (its
  // vertices weighed by height); anything else is hung under the head joint as it stands.
  const Eigen::Vector3f head_world = turned(joint_at[kHead]);
  Json new_roots = Json::array({first_joint + kHips});
  float lowest = std::numeric_limits<float>::max();
  // Hangs node `n` (whose parent's world matrix is the identity) under the head joint, keeping
  // where it is (turned with the rest for 0.x).
  auto hang_under_head = [&](std::size_t n) {
    Json& hung = doc["nodes"][n];
    Eigen::Matrix4f placed = LocalMatrix(hung);
    if (turn) {
      placed =
          Eigen::Affine3f(Eigen::AngleAxisf(static_cast<float>(M_PI), Eigen::Vector3f::UnitY()))
              .matrix() *
          placed;
    }
    placed.block<3, 1>(0, 3) -= head_world;
    hung.erase("translation");
    hung.erase("rotation");
    hung.erase("scale");
    hung["matrix"] = std::vector<float>(placed.data(), placed.data() + 16);
    Json& head_node = doc["nodes"][static_cast<std::size_t>(first_joint) + kHead];
    if (!head_node.contains("children")) head_node["children"] = Json::array();
    head_node["children"].push_back(n);
  };
  for (const Json& root_index : roots) {
    const auto r = root_index.get<std::size_t>();
    Json& node = doc["nodes"][r];
    const bool plain = node.contains("mesh") && !node.contains("matrix") &&
                       !node.contains("translation") && !node.contains("rotation") &&
                       !node.contains("scale");
    if (!plain) {
      // Its subtree is turned by the head joint now; its meshes' data stay as they are.
      hang_under_head(r);
      continue;
    }
    // A plain root's children (eyes, teeth as nodes of their own) follow the head rigidly.
    if (node.contains("children")) {
      const std::vector<std::size_t> children = node["children"].get<std::vector<std::size_t>>();
      node.erase("children");
      for (std::size_t c : children) hang_under_head(c);
    }
    node["skin"] = 0;
    new_roots.push_back(r);
    for (Json& primitive : doc["meshes"][node["mesh"].get<std::size_t>()]["primitives"]) {
      Result<std::vector<float*>> positions = glb.Floats(primitive["attributes"]["POSITION"], 3);
      if (!positions.ok()) return positions.status();
      std::vector<std::uint16_t> joint_data;
      std::vector<float> weight_data;
      for (const float* p : *positions) {
        std::array<std::uint16_t, 4> j;
        std::array<float, 4> w;
        weigh(p[1], &j, &w);
        lowest = std::min(lowest, p[1]);
        joint_data.insert(joint_data.end(), j.begin(), j.end());
        weight_data.insert(weight_data.end(), w.begin(), w.end());
      }
      const std::size_t n = positions->size();
      FACECAST_RETURN_IF_ERROR(flip_accessor(primitive["attributes"]["POSITION"]));
      if (primitive["attributes"].contains("NORMAL"))
        FACECAST_RETURN_IF_ERROR(flip_accessor(primitive["attributes"]["NORMAL"]));
      if (primitive.contains("targets")) {
        for (Json& target : primitive["targets"]) {
          for (const char* key : {"POSITION", "NORMAL"}) {
            if (target.contains(key)) FACECAST_RETURN_IF_ERROR(flip_accessor(target[key]));
          }
        }
      }
      primitive["attributes"]["JOINTS_0"] =
          glb.AddAccessor(joint_data.data(), joint_data.size() * 2, 5123, "VEC4", n);
      primitive["attributes"]["WEIGHTS_0"] =
          glb.AddAccessor(weight_data.data(), weight_data.size() * 4, 5126, "VEC4", n);
    }
  }

  // A head with nothing below the neck gets a plain neck and shoulders (skinned the same way).
  if (lowest > joint_at[kNeck].y()) {
    std::vector<Eigen::Vector3f> positions, normals;
    std::vector<std::uint32_t> indices;
    const Eigen::Vector3f neck = joint_at[kNeck];
    AddBox(neck + k * Eigen::Vector3f(-0.035f, -0.04f, -0.035f),
           Eigen::Vector3f(neck.x() + 0.035f * k, chin + 0.02f * k, neck.z() + 0.035f * k),
           &positions, &normals, &indices);
    AddBox(neck + k * Eigen::Vector3f(-0.17f, -0.24f, -0.08f),
           neck + Eigen::Vector3f(0.17f * k, -neck_skin, 0.07f * k), &positions, &normals,
           &indices);
    std::vector<std::uint16_t> joint_data;
    std::vector<float> weight_data;
    for (Eigen::Vector3f& p : positions) {
      std::array<std::uint16_t, 4> j;
      std::array<float, 4> w;
      weigh(p.y(), &j, &w);
      joint_data.insert(joint_data.end(), j.begin(), j.end());
      weight_data.insert(weight_data.end(), w.begin(), w.end());
      p = turned(p);
    }
    for (Eigen::Vector3f& n : normals) n = turned(n);
    Json primitive = {{"attributes",
                       {{"POSITION", glb.AddVec3(positions, true)},
                        {"NORMAL", glb.AddVec3(normals, false)},
                        {"JOINTS_0", glb.AddAccessor(joint_data.data(), joint_data.size() * 2, 5123,
                                                     "VEC4", positions.size())},
                        {"WEIGHTS_0", glb.AddAccessor(weight_data.data(), weight_data.size() * 4,
                                                      5126, "VEC4", positions.size())}}},
                      {"indices", glb.AddAccessor(indices.data(), indices.size() * 4, 5125,
                                                  "SCALAR", indices.size())},
                      {"material", doc["materials"].size()}};
    doc["materials"].push_back({{"name", "shirt"},
                                {"pbrMetallicRoughness",
                                 {{"baseColorFactor", {0.22, 0.3, 0.45, 1.0}},
                                  {"metallicFactor", 0.0},
                                  {"roughnessFactor", 0.8}}}});
    doc["meshes"].push_back({{"name", "Body"}, {"primitives", Json::array({primitive})}});
    doc["nodes"].push_back({{"name", "Body"}, {"mesh", doc["meshes"].size() - 1}, {"skin", 0}});
    new_roots.push_back(doc["nodes"].size() - 1);
  }
  roots = new_roots;

  // Expressions, bound to the face mesh's targets by ARKit name (any spelling: mouthSmile_L).
  auto target_of = [&](std::string_view name) {
    for (std::size_t t = 0; t < face_targets.size(); ++t) {
      if (CanonicalArkitName(face_targets[t]) == std::optional<std::string_view>(name))
        return static_cast<int>(t);
    }
    return -1;
  };
  struct Bound {
    std::string name;
    bool preset;
    std::vector<std::pair<int, float>> binds;  // (target, weight 0-1)
  };
  std::vector<Bound> expressions;
  for (const VrmPresetBind& p : kPresetBinds) {
    Bound e{std::string(p.preset), true, {}};
    for (std::size_t i = 0; i < p.targets.size() && !p.targets[i].empty(); ++i) {
      const int t = target_of(p.targets[i]);
      if (t >= 0) e.binds.emplace_back(t, p.weights[i]);
    }
    if (!e.binds.empty()) expressions.push_back(std::move(e));
  }
  expressions.push_back({"neutral", true, {}});
  if (options.perfect_sync) {
    for (std::size_t t = 0; t < face_targets.size(); ++t) {
      const std::optional<std::string_view> arkit = CanonicalArkitName(face_targets[t]);
      if (!arkit) continue;
      std::string name(*arkit);
      // VRM 0.x perfect-sync avatars (VRoid's) spell them PascalCase; 1.0 ones camelCase.
      if (options.version == 0) name[0] = static_cast<char>(std::toupper(name[0]));
      expressions.push_back({name, false, {{static_cast<int>(t), 1.0f}}});
    }
  }
  const auto is_emotion = [](const std::string& n) {
    return n == "happy" || n == "angry" || n == "sad" || n == "relaxed" || n == "surprised";
  };

  std::vector<std::string> used = doc.contains("extensionsUsed")
                                      ? doc["extensionsUsed"].get<std::vector<std::string>>()
                                      : std::vector<std::string>();
  if (options.version == 1) {
    Json preset = Json::object(), custom = Json::object();
    for (const Bound& e : expressions) {
      Json binds = Json::array();
      for (const auto& [t, w] : e.binds)
        binds.push_back({{"node", face_node}, {"index", t}, {"weight", w}});
      Json x = {{"morphTargetBinds", binds}, {"isBinary", false}};
      // Emotions let the blink through only partly (VRoid's exports do the same).
      x["overrideBlink"] = is_emotion(e.name) ? "blend" : "none";
      x["overrideLookAt"] = "none";
      x["overrideMouth"] = "none";
      (e.preset ? preset : custom)[e.name] = x;
    }
    Json human_bones = Json::object();
    for (const auto& [bone, node] : bones) human_bones[bone] = {{"node", node}};
    doc["extensions"]["VRMC_vrm"] = {
        {"specVersion", "1.0"},
        {"meta",
         {{"name", options.title},
          {"version", "1"},
          {"authors", Json::array({"Facecast (facecast-capture make-face)"})},
          {"licenseUrl", "https://vrm.dev/licenses/1.0/"},
          {"avatarPermission", "everyone"},
          {"commercialUsage", "corporation"},
          {"allowExcessivelyViolentUsage", false},
          {"allowExcessivelySexualUsage", false},
          {"allowPoliticalOrReligiousUsage", false},
          {"allowAntisocialOrHateUsage", false},
          {"creditNotation", "unnecessary"},
          {"allowRedistribution", true},
          {"modification", "allowModificationRedistribution"}}},
        {"humanoid", {{"humanBones", human_bones}}},
        {"expressions", {{"preset", preset}, {"custom", custom}}}};
    for (Json& material : doc["materials"]) {
      const Json factor = material["pbrMetallicRoughness"].value("baseColorFactor",
                                                                 Json::array({1.0, 1.0, 1.0, 1.0}));
      material["extensions"]["VRMC_materials_mtoon"] = {
          {"specVersion", "1.0"},
          {"shadeColorFactor",
           {0.7 * factor[0].get<double>(), 0.7 * factor[1].get<double>(),
            0.7 * factor[2].get<double>()}}};
    }
    used.insert(used.end(), {"VRMC_vrm", "VRMC_materials_mtoon"});
  } else {
    Json groups = Json::array();
    for (const Bound& e : expressions) {
      Json binds = Json::array();
      for (const auto& [t, w] : e.binds)
        binds.push_back({{"mesh", face_mesh}, {"index", t}, {"weight", 100.0f * w}});
      std::string name = e.name, preset_name = "unknown";
      for (const Vrm0Name& v : kVrm0Names) {
        if (e.preset && v.preset == e.name) name = v.name, preset_name = v.preset_name;
      }
      groups.push_back({{"name", name},
                        {"presetName", preset_name},
                        {"binds", binds},
                        {"materialValues", Json::array()},
                        {"isBinary", false}});
    }
    Json human_bones = Json::array();
    for (const auto& [bone, node] : bones)
      human_bones.push_back({{"bone", bone}, {"node", node}, {"useDefaultValues", true}});
    Json properties = Json::array();
    for (const Json& material : doc["materials"]) {
      properties.push_back(
          {{"name", material.value("name", "")},
           {"shader", "VRM/MToon"},
           {"renderQueue", 2000},
           {"floatProperties", Json::object()},
           {"vectorProperties",
            {{"_Color", material["pbrMetallicRoughness"].value(
                            "baseColorFactor", Json::array({1.0, 1.0, 1.0, 1.0}))}}},
           {"textureProperties", Json::object()},
           {"keywordMap", Json::object()},
           {"tagMap", {{"RenderType", "Opaque"}}}});
    }
    doc["extensions"]["VRM"] = {
        {"exporterVersion", "facecast-capture make-face"},
        {"specVersion", "0.0"},
        {"meta",
         {{"title", options.title},
          {"version", "1"},
          {"author", "Facecast (facecast-capture make-face)"},
          {"allowedUserName", "Everyone"},
          {"violentUssageName", "Disallow"},
          {"sexualUssageName", "Disallow"},
          {"commercialUssageName", "Allow"},
          {"licenseName", "CC0"}}},
        {"humanoid", {{"humanBones", human_bones}}},
        {"firstPerson",
         {{"firstPersonBone", first_joint + kHead},
          {"firstPersonBoneOffset", {{"x", 0.0}, {"y", 0.06}, {"z", 0.0}}}}},
        {"blendShapeMaster", {{"blendShapeGroups", groups}}},
        {"secondaryAnimation", {{"boneGroups", Json::array()}, {"colliderGroups", Json::array()}}},
        {"materialProperties", properties}};
    used.emplace_back("VRM");
  }
  doc["extensionsUsed"] = used;
  doc["asset"]["generator"] = "facecast-capture make-face --vrm " + std::to_string(options.version);
  return glb.Serialise();
}

Status WriteVrmAvatar(std::string_view glb, const VrmExportOptions& options,
                      const std::filesystem::path& path) {
  Result<std::string> bytes = ConvertGlbToVrm(glb, options);
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomically(path, *bytes);
}

}  // namespace facecast::capture::face
