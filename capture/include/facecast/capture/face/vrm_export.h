// VRM versions of the project's avatars: a GLB avatar as EncodeGlbAvatar writes it (or any GLB
// whose face mesh has ARKit-named morph targets in mesh.extras.targetNames) turned into a VRM 1.0
// (`VRMC_vrm`, `VRMC_materials_mtoon`) or VRM 0.x (`VRM`) file:
//  - a humanoid: hips -> spine -> chest -> neck -> head (and the limbs VRM requires, as bones
//    without geometry), the head joint just above the chin, the neck 7 cm below it;
//  - the avatar's meshes skinned to it by height (everything above the chin follows the head, below
//    it blends to the neck and then the chest), with a plain neck and shoulders added when the
//    avatar has nothing below the neck (our generated heads), so a VRM tool shows a bust;
//  - preset expressions bound to the morph targets (kVrmPresetBinds), and with `perfect_sync` one
//    custom expression per ARKit-named morph target, bound to it one to one;
//  - every material marked MToon (0.x materialProperties / 1.0 VRMC_materials_mtoon), base colour
//    kept.
// VRM 0.x files face -z (as UniVRM exports them): positions, normals and morph deltas are turned
// half a turn about +y. The output is deterministic for a given input and options.
#pragma once

#include <array>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

#include "facecast/shared/status.h"

namespace facecast::capture::face {

struct VrmExportOptions {
  int version = 1;            // 0: VRM 0.x, 1: VRM 1.0.
  bool perfect_sync = false;  // Also ARKit "perfect sync" custom expressions.
  std::string title = "Facecast avatar";
};

// One preset the exporter writes (VRM 1.0 name) and the morph targets it binds, with weights 0-1.
// A target the avatar lacks is left out; a preset that binds nothing is not written.
struct VrmPresetBind {
  std::string_view preset;
  std::array<std::string_view, 6> targets;  // Empty views end the list.
  std::array<float, 6> weights;
};
std::span<const VrmPresetBind> VrmPresetBinds();

Result<std::string> ConvertGlbToVrm(std::string_view glb, const VrmExportOptions& options);
// ConvertGlbToVrm + WriteFileAtomically.
Status WriteVrmAvatar(std::string_view glb, const VrmExportOptions& options,
                      const std::filesystem::path& path);

}  // namespace facecast::capture::face
