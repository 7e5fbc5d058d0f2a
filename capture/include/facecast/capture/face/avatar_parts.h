// The parts that make a generated face an avatar people want to look at, beyond the face mesh the
// tracker uses: eyes (sclera, iris, pupil) with upper and lower lids, eyebrows, upper and lower
// teeth, a tongue, a hair cap, and a neck with shoulders. Built procedurally and deterministically
// from the avatar's own face (no third-party data); written into the avatar's glb by
// EncodeGlbAvatar as separate meshes and materials. The face model (.fcface) does not have them.
//
// Each part carries its own morph targets, named by ARKit: the channel targets move what the
// channel moves (jawOpen the lower teeth and the tongue, the brow channels the brows and the upper
// lids, cheekSquint the lower lids), the eye sources of the viewer (eyeBlink*, eyeLook*) close the
// lids and turn the eyes, and eyeWide*/eyeSquint* open and narrow the lids for a mapping that has
// them. Coordinates are the face model's (metres, +Y up, +Z forward, +X the subject's left).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "facecast/capture/face/face_model.h"

namespace facecast::capture::face {

struct AvatarPart {
  std::string name;                        // "eyes", "eyelids", "brows", ...
  std::vector<Eigen::Vector3f> positions;  // Metres, in the face's frame.
  std::vector<Eigen::Vector3f> normals;    // Unit, outward.
  std::vector<Eigen::Vector3f> colors;     // Linear RGB albedo in [0, 1].
  std::vector<std::uint32_t> indices;      // Triangles, counter-clockwise seen from outside.
  float roughness = 0.6f;
  // Morph targets: ARKit names and per-vertex displacements at full weight.
  std::vector<std::string> target_names;
  std::vector<std::vector<Eigen::Vector3f>> targets;
  // How a vertex follows the head pose: 1 = with the head, 0 = with the chest (the shoulders).
  // Empty = every vertex with the head.
  std::vector<float> head_share;
};

struct AvatarPartsOptions {
  std::uint64_t identity = 0;  // Picks the hair, iris and shirt colours.
  Eigen::Vector3f skin{0.8f, 0.6f, 0.5f};
};

// The parts for `avatar` (MakeAvatar(generic, identity)); `generic` is the mean face it was made
// from (same topology), used to place the parts that sit inside the head (eyes, teeth, tongue) as
// they sit in the mean face, moved with the identity.
std::vector<AvatarPart> BuildAvatarParts(const FaceModel& generic, const FaceModel& avatar,
                                         const AvatarPartsOptions& options);

}  // namespace facecast::capture::face
