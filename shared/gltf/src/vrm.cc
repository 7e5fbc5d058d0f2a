// VRM 1.0 (VRMC_vrm, VRMC_materials_mtoon) and VRM 0.x (VRM) read into gltf::Vrm; see vrm.h.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include "vrm_reader.h"

namespace facecast::gltf {
namespace {

using Json = nlohmann::json;

std::string FormatNumber(float v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", static_cast<double>(v));
  return text;
}

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

// Reads one VRM expression's fields; structural mistakes (a field of the wrong JSON type) are
// errors naming the field, values out of range are warnings and the bind is dropped or clamped.
class VrmReader {
 public:
  VrmReader(const std::string& source, AvatarAsset* asset) : source_(source), asset_(asset) {}

  Status Error(const std::string& field, const std::string& what) const {
    return Status::Error(source_ + ": " + field + ": " + what);
  }
  void Warn(const std::string& field, const std::string& what) {
    asset_->warnings.push_back(field + ": " + what);
  }

  Result<int> Index(const Json& value, const std::string& field) const {
    if (!value.is_number_integer())
      return Error(field, "expected an integer index, got " + value.dump());
    const auto v = value.get<long long>();
    if (v < 0 || v > (1 << 24)) return Error(field, "index " + std::to_string(v) + " out of range");
    return static_cast<int>(v);
  }
  Result<float> Number(const Json& value, const std::string& field) const {
    if (!value.is_number() || !std::isfinite(value.get<double>()))
      return Error(field, "expected a number, got " + value.dump());
    return static_cast<float>(value.get<double>());
  }
  Result<bool> Bool(const Json& value, const std::string& field) const {
    if (!value.is_boolean()) return Error(field, "expected true or false, got " + value.dump());
    return value.get<bool>();
  }

  // A bind's target: checks the mesh has a morph target of that index.
  bool CheckTarget(int mesh, int target, const std::string& field) {
    if (mesh < 0 || mesh >= static_cast<int>(asset_->meshes.size())) {
      Warn(field, "mesh " + std::to_string(mesh) + " does not exist (the file has " +
                      std::to_string(asset_->meshes.size()) + "): bind ignored");
      return false;
    }
    const Mesh& m = asset_->meshes[static_cast<std::size_t>(mesh)];
    if (target >= static_cast<int>(m.target_names.size())) {
      Warn(field, "mesh '" + m.name + "' has " + std::to_string(m.target_names.size()) +
                      " morph targets, not " + std::to_string(target + 1) + ": bind ignored");
      return false;
    }
    return true;
  }

  Result<VrmOverride> Override(const Json& value, const std::string& field) const {
    if (value.is_string()) {
      const std::string s = value.get<std::string>();
      if (s == "none") return VrmOverride::kNone;
      if (s == "block") return VrmOverride::kBlock;
      if (s == "blend") return VrmOverride::kBlend;
    }
    return Error(field, "expected \"none\", \"block\" or \"blend\", got " + value.dump());
  }

  // VRM 1.0: one entry of expressions.preset or expressions.custom.
  Status Expression1(const std::string& name, bool preset, const Json& in,
                     const std::string& field) {
    if (!in.is_object()) return Error(field, "expected an expression object, got " + in.dump());
    VrmExpression e;
    e.name = name;
    e.preset = preset;
    if (auto it = in.find("morphTargetBinds"); it != in.end()) {
      if (!it->is_array()) return Error(field + ".morphTargetBinds", "expected an array");
      for (std::size_t b = 0; b < it->size(); ++b) {
        const Json& bind = (*it)[b];
        const std::string where = field + ".morphTargetBinds[" + std::to_string(b) + "]";
        if (!bind.is_object() || !bind.contains("node") || !bind.contains("index"))
          return Error(where, "expected {\"node\": N, \"index\": T, \"weight\": W}");
        Result<int> node = Index(bind["node"], where + ".node");
        if (!node.ok()) return node.status();
        Result<int> target = Index(bind["index"], where + ".index");
        if (!target.ok()) return target.status();
        float weight = 1.0f;
        if (bind.contains("weight")) {
          Result<float> w = Number(bind["weight"], where + ".weight");
          if (!w.ok()) return w.status();
          weight = *w;
        }
        if (*node >= static_cast<int>(asset_->nodes.size())) {
          Warn(where + ".node", "node " + std::to_string(*node) + " does not exist (the file has " +
                                    std::to_string(asset_->nodes.size()) + "): bind ignored");
          continue;
        }
        const int mesh = asset_->nodes[static_cast<std::size_t>(*node)].mesh;
        if (mesh < 0) {
          Warn(where + ".node", "node " + std::to_string(*node) + " has no mesh: bind ignored");
          continue;
        }
        if (!CheckTarget(mesh, *target, where + ".index")) continue;
        if (weight < 0.0f || weight > 1.0f) {
          Warn(where + ".weight", FormatNumber(weight) + " is outside 0-1: clamped");
          weight = std::clamp(weight, 0.0f, 1.0f);
        }
        e.binds.push_back({mesh, *target, weight});
      }
    }
    if (in.contains("materialColorBinds") || in.contains("textureTransformBinds")) {
      const bool any =
          (in.contains("materialColorBinds") && !in["materialColorBinds"].empty()) ||
          (in.contains("textureTransformBinds") && !in["textureTransformBinds"].empty());
      if (any) material_binds_.push_back(name);
    }
    if (auto it = in.find("isBinary"); it != in.end()) {
      Result<bool> b = Bool(*it, field + ".isBinary");
      if (!b.ok()) return b.status();
      e.is_binary = *b;
    }
    const std::pair<const char*, VrmOverride*> overrides[] = {
        {"overrideBlink", &e.override_blink},
        {"overrideLookAt", &e.override_look_at},
        {"overrideMouth", &e.override_mouth}};
    for (const auto& [key, out] : overrides) {
      if (auto it = in.find(key); it != in.end()) {
        Result<VrmOverride> o = Override(*it, field + "." + key);
        if (!o.ok()) return o.status();
        *out = *o;
      }
    }
    return Add(std::move(e), field);
  }

  // VRM 0.x: one blendShapeGroups entry.
  Status Group0(const Json& in, const std::string& field) {
    if (!in.is_object()) return Error(field, "expected a blend shape group object");
    std::string group_name;
    if (auto it = in.find("name"); it != in.end() && it->is_string())
      group_name = it->get<std::string>();
    std::string preset_name = "unknown";
    if (auto it = in.find("presetName"); it != in.end()) {
      if (!it->is_string()) return Error(field + ".presetName", "expected a string");
      preset_name = it->get<std::string>();
    }
    VrmExpression e;
    std::string_view preset = VrmPresetName(preset_name);
    // 0.x has no "surprised" preset; exporters write it as a custom group of that name.
    if (Lower(preset_name) == "unknown" && Lower(group_name) == "surprised") preset = "surprised";
    if (!preset.empty()) {
      e.name = std::string(preset);
      e.preset = true;
    } else {
      if (Lower(preset_name) != "unknown") {
        Warn(field + ".presetName", "'" + preset_name +
                                        "' is not a VRM 0.x preset (a i u e o blink joy angry "
                                        "sorrow fun lookup lookdown lookleft lookright blink_l "
                                        "blink_r neutral unknown): read as a custom expression");
      }
      if (group_name.empty()) {
        Warn(field, "a custom blend shape group without a name: ignored");
        return Status::Ok();
      }
      e.name = group_name;
    }
    const std::string label = field + " ('" + (group_name.empty() ? e.name : group_name) + "')";
    if (auto it = in.find("binds"); it != in.end()) {
      if (!it->is_array()) return Error(label + ".binds", "expected an array");
      for (std::size_t b = 0; b < it->size(); ++b) {
        const Json& bind = (*it)[b];
        const std::string where = label + ".binds[" + std::to_string(b) + "]";
        if (!bind.is_object() || !bind.contains("mesh") || !bind.contains("index"))
          return Error(where, "expected {\"mesh\": M, \"index\": T, \"weight\": 0-100}");
        Result<int> mesh = Index(bind["mesh"], where + ".mesh");
        if (!mesh.ok()) return mesh.status();
        Result<int> target = Index(bind["index"], where + ".index");
        if (!target.ok()) return target.status();
        float weight = 100.0f;
        if (bind.contains("weight")) {
          Result<float> w = Number(bind["weight"], where + ".weight");
          if (!w.ok()) return w.status();
          weight = *w;
        }
        if (!CheckTarget(*mesh, *target, where)) continue;
        if (weight < 0.0f || weight > 100.0f) {
          Warn(where + ".weight", FormatNumber(weight) + " is outside 0-100: clamped");
          weight = std::clamp(weight, 0.0f, 100.0f);
        }
        e.binds.push_back({*mesh, *target, weight / 100.0f});
      }
    }
    if (auto it = in.find("materialValues"); it != in.end() && it->is_array() && !it->empty())
      material_binds_.push_back(e.name);
    if (auto it = in.find("isBinary"); it != in.end()) {
      Result<bool> b = Bool(*it, label + ".isBinary");
      if (!b.ok()) return b.status();
      e.is_binary = *b;
    }
    return Add(std::move(e), label);
  }

  Status Add(VrmExpression e, const std::string& field) {
    if (asset_->vrm.FindExpression(e.name) >= 0) {
      Warn(field, "a second expression named '" + e.name + "': ignored, the first is used");
      return Status::Ok();
    }
    if (e.binds.empty() && e.name != "neutral") moves_nothing_.push_back(e.name);
    asset_->vrm.expressions.push_back(std::move(e));
    return Status::Ok();
  }

  void Bone(const std::string& bone, const Json& node, const std::string& field) {
    Result<int> index = Index(node, field);
    if (!index.ok() || *index >= static_cast<int>(asset_->nodes.size())) {
      Warn(field, (index.ok() ? "node " + std::to_string(*index) + " does not exist"
                              : "not a node index: " + node.dump()) +
                      ": bone '" + bone + "' ignored");
      return;
    }
    if (asset_->vrm.FindBone(bone) >= 0) {
      Warn(field, "bone '" + bone + "' given twice: the first is used");
      return;
    }
    asset_->vrm.human_bones.push_back({bone, *index});
  }

  // The warnings collected over all expressions, one line each.
  void Summarise(const std::string& field) {
    auto list = [](const std::vector<std::string>& names) {
      std::string s;
      for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
      return s;
    };
    if (!moves_nothing_.empty()) {
      Warn(field,
           std::to_string(moves_nothing_.size()) +
               " expression(s) bind no morph target and move nothing: " + list(moves_nothing_));
    }
    if (!material_binds_.empty()) {
      Warn(field, "material colour/texture binds are not applied (" +
                      std::to_string(material_binds_.size()) +
                      " expression(s): " + list(material_binds_) + ")");
    }
  }

 private:
  const std::string& source_;
  AvatarAsset* asset_;
  std::vector<std::string> moves_nothing_;
  std::vector<std::string> material_binds_;
};

Status ReadVrm1(const Json& ext, const Json& doc, VrmReader* r, AvatarAsset* asset) {
  asset->vrm.version = VrmVersion::kVrm1;
  if (!ext.is_object()) return r->Error("extensions.VRMC_vrm", "expected an object");
  if (auto h = ext.find("humanoid"); h != ext.end()) {
    const std::string field = "VRMC_vrm.humanoid.humanBones";
    if (!h->is_object() || !h->contains("humanBones") || !(*h)["humanBones"].is_object())
      return r->Error(field, "expected an object {\"hips\": {\"node\": N}, ...}");
    for (const auto& [bone, value] : (*h)["humanBones"].items()) {
      if (!value.is_object() || !value.contains("node"))
        return r->Error(field + "." + bone, "expected {\"node\": N}");
      r->Bone(bone, value["node"], field + "." + bone + ".node");
    }
  }
  if (auto e = ext.find("expressions"); e != ext.end()) {
    if (!e->is_object()) return r->Error("VRMC_vrm.expressions", "expected an object");
    if (auto p = e->find("preset"); p != e->end()) {
      if (!p->is_object()) return r->Error("VRMC_vrm.expressions.preset", "expected an object");
      for (const auto& [name, value] : p->items()) {
        const std::string field = "VRMC_vrm.expressions.preset." + name;
        const bool known =
            std::find(kVrmPresets.begin(), kVrmPresets.end(), name) != kVrmPresets.end();
        if (!known) {
          r->Warn(
              field, "'" + name + "' is not a VRM 1.0 preset (" + [] {
                std::string s;
                for (std::string_view q : kVrmPresets) s += (s.empty() ? "" : " ") + std::string(q);
                return s;
              }() + "): read as a custom expression");
        }
        FACECAST_RETURN_IF_ERROR(r->Expression1(name, known, value, field));
      }
    }
    if (auto c = e->find("custom"); c != e->end()) {
      if (!c->is_object()) return r->Error("VRMC_vrm.expressions.custom", "expected an object");
      for (const auto& [name, value] : c->items())
        FACECAST_RETURN_IF_ERROR(
            r->Expression1(name, false, value, "VRMC_vrm.expressions.custom." + name));
    }
    r->Summarise("VRMC_vrm.expressions");
  }
  if (auto l = ext.find("lookAt"); l != ext.end() && l->is_object()) {
    VrmLookAt& look = asset->vrm.look_at;
    look.bones = l->value("type", std::string("bone")) == "bone";
    const std::pair<const char*, float*> maps[] = {
        {"rangeMapHorizontalInner", &look.horizontal_inner_deg},
        {"rangeMapHorizontalOuter", &look.horizontal_outer_deg},
        {"rangeMapVerticalDown", &look.vertical_down_deg},
        {"rangeMapVerticalUp", &look.vertical_up_deg}};
    for (const auto& [key, out] : maps) {
      if (!l->contains(key) || !(*l)[key].is_object() || !(*l)[key].contains("outputScale"))
        continue;
      Result<float> v = r->Number((*l)[key]["outputScale"],
                                  std::string("VRMC_vrm.lookAt.") + key + ".outputScale");
      if (!v.ok()) return v.status();
      *out = *v;
    }
  }
  // MToon: drawn lit with the core material's base colour and texture (the shade colour, rim,
  // outline and matcap are not drawn), even where KHR_materials_unlit is its fallback.
  if (auto m = doc.find("materials"); m != doc.end() && m->is_array()) {
    for (std::size_t i = 0; i < m->size() && i < asset->materials.size(); ++i) {
      const Json& material = (*m)[i];
      if (!material.is_object() || !material.contains("extensions") ||
          !material["extensions"].is_object() ||
          !material["extensions"].contains("VRMC_materials_mtoon"))
        continue;
      asset->materials[i].unlit = false;
      ++asset->vrm.mtoon_materials;
    }
  }
  return Status::Ok();
}

Status ReadVrm0(const Json& ext, const Json& doc, VrmReader* r, AvatarAsset* asset) {
  asset->vrm.version = VrmVersion::kVrm0;
  if (!ext.is_object()) return r->Error("extensions.VRM", "expected an object");
  if (auto h = ext.find("humanoid"); h != ext.end()) {
    const std::string field = "VRM.humanoid.humanBones";
    if (!h->is_object() || !h->contains("humanBones") || !(*h)["humanBones"].is_array())
      return r->Error(field, "expected an array [{\"bone\": \"hips\", \"node\": N}, ...]");
    const Json& bones = (*h)["humanBones"];
    for (std::size_t i = 0; i < bones.size(); ++i) {
      const std::string where = field + "[" + std::to_string(i) + "]";
      if (!bones[i].is_object() || !bones[i].contains("bone") || !bones[i]["bone"].is_string() ||
          !bones[i].contains("node"))
        return r->Error(where, "expected {\"bone\": NAME, \"node\": N}");
      r->Bone(bones[i]["bone"].get<std::string>(), bones[i]["node"], where + ".node");
    }
  }
  if (auto b = ext.find("blendShapeMaster"); b != ext.end()) {
    const std::string field = "VRM.blendShapeMaster.blendShapeGroups";
    if (!b->is_object() ||
        (b->contains("blendShapeGroups") && !(*b)["blendShapeGroups"].is_array()))
      return r->Error(field, "expected an array of blend shape groups");
    if (b->contains("blendShapeGroups")) {
      const Json& groups = (*b)["blendShapeGroups"];
      for (std::size_t i = 0; i < groups.size(); ++i)
        FACECAST_RETURN_IF_ERROR(r->Group0(groups[i], field + "[" + std::to_string(i) + "]"));
    }
    r->Summarise(field);
  }
  if (auto f = ext.find("firstPerson"); f != ext.end() && f->is_object()) {
    VrmLookAt& look = asset->vrm.look_at;
    look.bones = f->value("lookAtTypeName", std::string("Bone")) == "Bone";
    const std::pair<const char*, float*> maps[] = {
        {"lookAtHorizontalInner", &look.horizontal_inner_deg},
        {"lookAtHorizontalOuter", &look.horizontal_outer_deg},
        {"lookAtVerticalDown", &look.vertical_down_deg},
        {"lookAtVerticalUp", &look.vertical_up_deg}};
    for (const auto& [key, out] : maps) {
      if (!f->contains(key) || !(*f)[key].is_object() || !(*f)[key].contains("yRange")) continue;
      Result<float> v =
          r->Number((*f)[key]["yRange"], std::string("VRM.firstPerson.") + key + ".yRange");
      if (!v.ok()) return v.status();
      *out = *v;
    }
  }
  // materialProperties[i] describes materials[i]: MToon drawn lit, the Unlit shaders unlit.
  if (auto m = ext.find("materialProperties"); m != ext.end() && m->is_array()) {
    for (std::size_t i = 0; i < m->size() && i < asset->materials.size(); ++i) {
      const Json& properties = (*m)[i];
      if (!properties.is_object() || !properties.contains("shader") ||
          !properties["shader"].is_string())
        continue;
      const std::string shader = properties["shader"].get<std::string>();
      // A material whose core part has no base colour texture takes MToon's _MainTex (some 0.x
      // exporters keep the texture only there).
      if (asset->materials[i].base_color_image < 0 && properties.contains("textureProperties") &&
          properties["textureProperties"].is_object() &&
          properties["textureProperties"].contains("_MainTex") &&
          properties["textureProperties"]["_MainTex"].is_number_integer() &&
          doc.contains("textures") && doc["textures"].is_array()) {
        const auto texture = properties["textureProperties"]["_MainTex"].get<long long>();
        if (texture >= 0 && texture < static_cast<long long>(doc["textures"].size()) &&
            doc["textures"][static_cast<std::size_t>(texture)].contains("source") &&
            doc["textures"][static_cast<std::size_t>(texture)]["source"].is_number_integer()) {
          const auto image =
              doc["textures"][static_cast<std::size_t>(texture)]["source"].get<long long>();
          if (image >= 0 && image < static_cast<long long>(asset->images.size()) &&
              !asset->images[static_cast<std::size_t>(image)].rgba.empty())
            asset->materials[i].base_color_image = static_cast<int>(image);
        }
      }
      if (shader == "VRM/MToon") {
        asset->materials[i].unlit = false;
        ++asset->vrm.mtoon_materials;
      } else if (shader.rfind("VRM/Unlit", 0) == 0) {
        asset->materials[i].unlit = true;
        ++asset->vrm.unlit_materials;
      }
    }
  }
  return Status::Ok();
}

}  // namespace

const char* VrmVersionName(VrmVersion version) {
  switch (version) {
    case VrmVersion::kNone:
      return "none";
    case VrmVersion::kVrm0:
      return "VRM 0.x";
    case VrmVersion::kVrm1:
      return "VRM 1.0";
  }
  return "?";
}

VrmPresetGroup PresetGroup(std::string_view name) {
  if (name == "aa" || name == "ih" || name == "ou" || name == "ee" || name == "oh")
    return VrmPresetGroup::kMouth;
  if (name == "blink" || name == "blinkLeft" || name == "blinkRight") return VrmPresetGroup::kBlink;
  if (name == "lookUp" || name == "lookDown" || name == "lookLeft" || name == "lookRight")
    return VrmPresetGroup::kLookAt;
  return VrmPresetGroup::kOther;
}

std::string_view VrmPresetName(std::string_view name) {
  const std::string lower = Lower(name);
  static constexpr std::pair<std::string_view, std::string_view> kVrm0[] = {
      {"a", "aa"},
      {"i", "ih"},
      {"u", "ou"},
      {"e", "ee"},
      {"o", "oh"},
      {"joy", "happy"},
      {"sorrow", "sad"},
      {"fun", "relaxed"},
      {"blink_l", "blinkLeft"},
      {"blink_r", "blinkRight"},
      {"lookup", "lookUp"},
      {"lookdown", "lookDown"},
      {"lookleft", "lookLeft"},
      {"lookright", "lookRight"},
  };
  for (const auto& [old_name, new_name] : kVrm0) {
    if (lower == old_name) return new_name;
  }
  for (std::string_view preset : kVrmPresets) {
    if (Lower(preset) == lower) return preset;
  }
  return {};
}

int Vrm::FindExpression(std::string_view name) const {
  for (std::size_t i = 0; i < expressions.size(); ++i) {
    if (expressions[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

int Vrm::FindBone(std::string_view bone) const {
  for (const VrmHumanBone& b : human_bones) {
    if (b.bone == bone) return b.node;
  }
  return -1;
}

namespace detail {

Status ReadVrm(const nlohmann::json& doc, const std::string& source, AvatarAsset* asset) {
  asset->vrm = Vrm{};
  if (!doc.contains("extensions") || !doc["extensions"].is_object()) return Status::Ok();
  const Json& extensions = doc["extensions"];
  VrmReader reader(source, asset);
  if (extensions.contains("VRMC_vrm")) {
    FACECAST_RETURN_IF_ERROR(ReadVrm1(extensions["VRMC_vrm"], doc, &reader, asset));
  } else if (extensions.contains("VRM")) {
    FACECAST_RETURN_IF_ERROR(ReadVrm0(extensions["VRM"], doc, &reader, asset));
    // VRM 0.x models face -z (Unity's export); turn them to face +z like every glTF.
    const glm::quat half_turn(0.0f, 0.0f, 1.0f, 0.0f);
    for (int root : asset->roots) {
      Node& node = asset->nodes[static_cast<std::size_t>(root)];
      if (node.has_matrix) {
        node.matrix = glm::mat4_cast(half_turn) * node.matrix;
      } else {
        node.translation = half_turn * node.translation;
        node.rotation = half_turn * node.rotation;
      }
    }
  } else {
    return Status::Ok();
  }
  Vrm& vrm = asset->vrm;
  vrm.head = vrm.FindBone("head");
  vrm.neck = vrm.FindBone("neck");
  vrm.left_eye = vrm.FindBone("leftEye");
  vrm.right_eye = vrm.FindBone("rightEye");
  const char* field = vrm.version == VrmVersion::kVrm1 ? "VRMC_vrm.humanoid" : "VRM.humanoid";
  if (vrm.head < 0) {
    reader.Warn(field, "no head bone: the head pose turns the whole model");
  } else if (std::find(asset->node_order.begin(), asset->node_order.end(), vrm.head) ==
             asset->node_order.end()) {
    reader.Warn(field, "the head bone's node is not in the displayed scene: ignored");
    vrm.head = vrm.neck = -1;
  }
  return Status::Ok();
}

std::string VrmSummary(const Vrm& vrm) {
  int presets = 0;
  for (const VrmExpression& e : vrm.expressions) presets += e.preset ? 1 : 0;
  std::string s = std::string(VrmVersionName(vrm.version)) + ": " +
                  std::to_string(vrm.expressions.size()) + " expressions (" +
                  std::to_string(presets) + " preset, " +
                  std::to_string(vrm.expressions.size() - static_cast<std::size_t>(presets)) +
                  " custom) driven from the channels; humanoid of " +
                  std::to_string(vrm.human_bones.size()) + " bones";
  s += vrm.head >= 0
           ? std::string(", the head pose turns its ") + (vrm.neck >= 0 ? "neck and head" : "head")
           : ", no head bone";
  if (vrm.look_at.bones && (vrm.left_eye >= 0 || vrm.right_eye >= 0))
    s += ", the eye sources its eye bones";
  if (vrm.version == VrmVersion::kVrm0) {
    s += "; MToon materials drawn lit with their base colour: " +
         std::to_string(vrm.mtoon_materials) +
         ", VRM/Unlit* drawn unlit: " + std::to_string(vrm.unlit_materials) +
         "; material binds, spring bones (secondaryAnimation) and first-person meshes ignored";
  } else {
    s += "; material binds and firstPerson meshes ignored";
  }
  return s;
}

}  // namespace detail
}  // namespace facecast::gltf
