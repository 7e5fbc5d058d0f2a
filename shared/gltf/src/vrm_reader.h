// Reading the VRM extensions into AvatarAsset::vrm (vrm.h). Private to facecast::gltf.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "facecast/gltf/avatar_asset.h"
#include "facecast/shared/status.h"

namespace facecast::gltf::detail {

// Reads VRMC_vrm (1.0, preferred when both are present) or VRM (0.x) from the document `doc` into
// asset->vrm, once the meshes, materials and nodes are read (the binds and bones are checked
// against them). A field of the wrong JSON type is an error naming it ("a.vrm: VRMC_vrm.expressions
// .preset.aa.morphTargetBinds[0].index: expected an integer index, got \"x\""); a bind or bone that
// points nowhere, a weight out of range, an unknown preset, an expression that binds nothing are
// warnings naming the field (asset->warnings), and the rest loads. VRM 0.x scenes are turned half a
// turn about +y (their roots), so the model faces +z. MToon materials are drawn lit, VRM 0.x's
// VRM/Unlit* unlit.
Status ReadVrm(const nlohmann::json& doc, const std::string& source, AvatarAsset* asset);

// The load report's note on VRMC_vrm / VRM: version, expressions, humanoid, what is not applied.
std::string VrmSummary(const Vrm& vrm);

}  // namespace facecast::gltf::detail
