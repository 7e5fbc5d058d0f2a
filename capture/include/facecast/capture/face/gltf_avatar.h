// Writes a face model as a glTF 2.0 binary (.glb) avatar the viewer can show and drive:
// one node "head" at the scene root (drive head pose through it) holding one mesh with one
// primitive (POSITION, NORMAL, TEXCOORD_0, COLOR_0, indices) and one morph target per channel
// present in the model (POSITION and NORMAL deltas), in kChannels order, named by kChannels in
// mesh.extras.targetNames; a material with baseColorFactor = the skin tone, and COLOR_0 = albedo /
// skin clamped to [0, 1] (glTF multiplies the two), so a viewer that ignores COLOR_0 still shows
// skin, and one that uses it shows lips, mouth, brows and irises.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>

#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

struct GltfAvatarOptions {
  std::string name = "facecast_face";
  Eigen::Vector3f skin{0.8f, 0.6f, 0.5f};  // Linear RGB, the material's base colour.
};

// Serialises to GLB bytes (deterministic for a given model and options).
Result<std::string> EncodeGlbAvatar(const FaceModel& model, const GltfAvatarOptions& options);
// EncodeGlbAvatar + WriteFileAtomically.
Status WriteGlbAvatar(const FaceModel& model, const GltfAvatarOptions& options,
                      const std::filesystem::path& path);

}  // namespace facecast::capture::face
