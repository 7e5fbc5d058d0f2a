// Writes a face model as a glTF 2.0 binary (.glb) avatar the viewer can show and drive:
// one node "head" at the scene root (drive head pose through it) holding one mesh with one
// primitive (POSITION, NORMAL, TEXCOORD_0, COLOR_0, indices) and one morph target per channel
// present in the model (POSITION and NORMAL deltas), in kChannels order, named by kChannels in
// mesh.extras.targetNames; a material with baseColorFactor = the skin tone, and COLOR_0 = albedo /
// skin clamped to [0, 1] (glTF multiplies the two), so a viewer that ignores COLOR_0 still shows
// skin, and one that uses it shows lips, mouth, brows and irises.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "facecast/capture/face/avatar_parts.h"
#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

struct GltfAvatarOptions {
  std::string name = "facecast_face";
  Eigen::Vector3f skin{0.8f, 0.6f, 0.5f};  // Linear RGB, the material's base colour.
  // The avatar-only parts (BuildAvatarParts). With parts the file has a small rig, so that the
  // head pose turns the head and not the shoulders: joints "chest" -> "neck" -> "head" (the head
  // joint at the model's origin, the neck's 10.5 cm below it), the face mesh (node "face") and the
  // rigid parts as children of "head", and the parts with a `head_share` (neck and shoulders)
  // skinned to the three joints. Each part is its own mesh and material; baseColorFactor is the
  // part's brightest albedo per channel and COLOR_0 the albedo over it.
  std::vector<AvatarPart> parts;
};

// Serialises to GLB bytes (deterministic for a given model and options).
Result<std::string> EncodeGlbAvatar(const FaceModel& model, const GltfAvatarOptions& options);
// A glTF head as the synthetic camera renders it: the model (neutral and ARKit-named targets in
// the scene's frame, albedo = baseColorFactor x COLOR_0) and the base colour texture, if any, as
// linear RGB (CV_32FC3, sRGB decoded). Node transforms are honoured; a skinned mesh is read through
// its skin (joint world matrices x inverse bind matrices, blended by WEIGHTS_0) in the pose the
// file stores, not through its node; a head that is not 0.10-0.25 units wide is scaled to
// kNominalHeadWidthM (`scale` says by how much). LoadFaceModelAny() is this with the texture baked
// into the vertex colours.
struct GltfHead {
  FaceModel model;
  cv::Mat texture;
  bool skinned = false;
  float scale = 1.0f;
};
Result<GltfHead> LoadGltfHead(const std::filesystem::path& path);

// The project's own avatar, as `make-face --avatar NAME=K` writes it
// (assets/face/facecast_face_NAME.glb): MakeAvatar(generic, K) with SkinTone(K), named
// "facecast_face_NAME", with its parts (BuildAvatarParts). Deterministic: the committed files are
// checked against it byte for byte.
Result<std::string> EncodeProjectAvatar(const FaceModel& generic, const std::string& name,
                                        std::uint64_t identity);

// EncodeGlbAvatar + WriteFileAtomically.
Status WriteGlbAvatar(const FaceModel& model, const GltfAvatarOptions& options,
                      const std::filesystem::path& path);

}  // namespace facecast::capture::face
