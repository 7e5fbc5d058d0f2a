// VRM avatars as data (no GL): the expressions and the humanoid of a VRM 1.0 file (`VRMC_vrm`) or a
// VRM 0.x file (the `VRM` extension's blendShapeMaster and humanoid), in one form. The reader
// (avatar_asset.h) fills AvatarAsset::vrm; the viewer drives the expressions from the channels and
// turns the humanoid's head and neck with the head pose.
//
// VRM 0.x is brought to 1.0's terms: preset names become 1.0's ("a" -> "aa", "joy" -> "happy",
// "blink_l" -> "blinkLeft"), bind weights 0-100 become 0-1, mesh + morph index become mesh + target
// index, and the model, which faces -z in 0.x, is turned half a turn about +y by the reader so that
// every avatar faces +z as glTF says (VRM 1.0 already does).
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

namespace facecast::gltf {

enum class VrmVersion { kNone, kVrm0, kVrm1 };
const char* VrmVersionName(VrmVersion version);  // "none", "VRM 0.x", "VRM 1.0".

// How an expression holds back the blink, look-at or mouth expressions while it is on (VRM 1.0
// overrideBlink / overrideLookAt / overrideMouth): kBlock zeroes them when this weight is > 0,
// kBlend multiplies them by (1 - this weight).
enum class VrmOverride { kNone, kBlock, kBlend };

// One morph target an expression moves: the mesh's target `target` (Mesh::target_names index) by
// `weight` (0-1) at full expression weight.
struct VrmMorphBind {
  int mesh = -1;
  int target = -1;
  float weight = 1.0f;
};

struct VrmExpression {
  // A preset in VRM 1.0's spelling (kVrmPresets), or the custom expression's own name.
  std::string name;
  bool preset = false;
  std::vector<VrmMorphBind> binds;
  bool is_binary = false;  // The weight snaps to 0 or 1 (above 0.5 is 1).
  VrmOverride override_blink = VrmOverride::kNone;
  VrmOverride override_look_at = VrmOverride::kNone;
  VrmOverride override_mouth = VrmOverride::kNone;
};

// The VRM 1.0 preset expressions, in the specification's order.
inline constexpr std::array<std::string_view, 18> kVrmPresets = {
    "happy",      "angry",  "sad",      "relaxed",  "surprised", "aa",
    "ih",         "ou",     "ee",       "oh",       "blink",     "blinkLeft",
    "blinkRight", "lookUp", "lookDown", "lookLeft", "lookRight", "neutral",
};
// Which group a preset belongs to, for the overrides: the mouth (aa ih ou ee oh), the blink (blink
// blinkLeft blinkRight) or the look-at (lookUp lookDown lookLeft lookRight).
enum class VrmPresetGroup { kOther, kMouth, kBlink, kLookAt };
VrmPresetGroup PresetGroup(std::string_view preset_name);
// The VRM 1.0 name of a VRM 0.x presetName ("a" -> "aa", "joy" -> "happy", "blink_l" ->
// "blinkLeft", any case), of a 1.0 name in any case, or "" when it is neither ("unknown" is "").
std::string_view VrmPresetName(std::string_view name);

// A humanoid bone: its VRM name ("hips", "neck", "head", ...) and node.
struct VrmHumanBone {
  std::string bone;
  int node = -1;
};

// How the eyes look around: by the humanoid's leftEye/rightEye bones (VRM 1.0 lookAt.type "bone",
// 0.x firstPerson.lookAtTypeName "Bone") or by the look expressions. For bones, the largest turn
// in degrees (each range map's outputScale, 0.x's yRange) inward, outward, down and up.
struct VrmLookAt {
  bool bones = false;
  float horizontal_inner_deg = 10.0f;
  float horizontal_outer_deg = 10.0f;
  float vertical_down_deg = 10.0f;
  float vertical_up_deg = 10.0f;
};

struct Vrm {
  VrmVersion version = VrmVersion::kNone;
  std::vector<VrmExpression> expressions;  // Presets and custom ones, in file order.
  std::vector<VrmHumanBone> human_bones;
  int head = -1;  // The humanoid's head and neck nodes, or -1.
  int neck = -1;
  int left_eye = -1;  // Its eyes, or -1.
  int right_eye = -1;
  VrmLookAt look_at;
  int mtoon_materials = 0;  // Materials drawn lit with their base colour instead of MToon.
  int unlit_materials = 0;  // VRM 0.x VRM/Unlit* shaders, drawn unlit.

  bool present() const { return version != VrmVersion::kNone; }
  // The expression of that name (presets in 1.0 spelling), or -1.
  int FindExpression(std::string_view name) const;
  // The node of a humanoid bone, or -1.
  int FindBone(std::string_view bone) const;
};

}  // namespace facecast::gltf
