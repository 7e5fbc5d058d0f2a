// The per-frame, GPU-free state of one avatar on screen: its morph-target weights, its placement,
// the world matrix of every node and the joint matrices of every skin. Buffers are sized once in
// the constructor from the asset; Update() and the helpers below allocate nothing (tests/viewer
// proves it with a counting allocator), so the render loop can run them every frame.
#pragma once

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <span>
#include <vector>

#include "facecast/shared/frame.h"
#include "facecast/viewer/avatar_asset.h"

namespace facecast::viewer {

// The head pose of a frame as a transform of the avatar about `pivot` (its head centre, scene
// units). The participant's tracking space looks down -z; the avatar faces +z (towards the viewer),
// so the rotation is turned by 180 degrees about +y: a participant who looks down or to their left
// makes the avatar do the same. `position_m` is taken relative to `reference` (say, the first pose
// received) and each axis is clamped to +-max_offset_m so a drifting tracker cannot fly the avatar
// off its slot; `units_per_metre` converts to the avatar's normalised scale.
glm::mat4 HeadPoseTransform(const HeadPose& pose, const HeadPose& reference, const glm::vec3& pivot,
                            float units_per_metre, float max_offset_m = 0.3f);

class AvatarState {
 public:
  explicit AvatarState(const AvatarAsset& asset);

  const AvatarAsset& asset() const { return *asset_; }
  // Avatar-wide morph weights (asset.target_count), written by RetargetMap::Apply.
  std::span<float> target_weights() { return target_weights_; }
  std::span<const float> target_weights() const { return target_weights_; }

  // Recomputes node world matrices and joint matrices from `placement` (scene -> world).
  void Update(const glm::mat4& placement);

  // A rigged avatar (AvatarAsset::head_joint >= 0) turns its head, not its body: Update() rotates
  // the neck joint by kNeckShare of `rotation` (a slerp from identity) about the neck, and the head
  // joint by the rest about the head, so the head ends turned by `rotation` (avatar frame, as
  // HeadPoseTransform's). Without a neck joint the head takes it all.
  bool rigged() const { return asset_->head_joint >= 0; }
  void SetHeadRotation(const glm::quat& rotation) { head_rotation_ = rotation; }
  // A VRM's eye bones (AvatarAsset::vrm.left_eye/right_eye), turned in their own frame
  // (VrmEyeRotations in retarget.h says by how much); identity leaves them at rest.
  void SetEyeRotations(const glm::quat& left, const glm::quat& right) {
    left_eye_rotation_ = left;
    right_eye_rotation_ = right;
  }

  const glm::mat4& NodeWorld(int node) const { return world_[static_cast<std::size_t>(node)]; }
  // For skin s: joint_world * inverse_bind per joint, in world space (glTF ignores the skinned
  // node's own transform).
  std::span<const glm::mat4> JointMatrices(int skin) const;

 private:
  const AvatarAsset* asset_;
  std::vector<float> target_weights_;
  std::vector<glm::mat4> world_;
  std::vector<glm::mat4> joints_;         // All skins, concatenated.
  std::vector<std::size_t> joint_first_;  // Per skin.
  glm::quat head_rotation_{1.0f, 0.0f, 0.0f, 0.0f};
  glm::quat left_eye_rotation_{1.0f, 0.0f, 0.0f, 0.0f};
  glm::quat right_eye_rotation_{1.0f, 0.0f, 0.0f, 0.0f};
};

// How much of a head turn the neck takes (the cervical spine turns about 40 % of the head's yaw
// below C2; the rest is the atlanto-axial joint).
inline constexpr float kNeckShare = 0.4f;

// CPU morphing: out = base + sum_t(weights[t] * delta[t]) for positions and normals (normals
// re-normalised). `weights` are the mesh's own targets (Mesh::first_target onward). The reference
// the GPU path is tested against, and the benchmark's baseline.
void MorphCpu(const Primitive& primitive, std::span<const float> weights,
              std::span<glm::vec3> positions, std::span<glm::vec3> normals);

// CPU linear-blend skinning of already-morphed positions and normals.
void SkinCpu(const Primitive& primitive, std::span<const glm::mat4> joint_matrices,
             std::span<glm::vec3> positions, std::span<glm::vec3> normals);

// The targets a draw has to blend: the indices and weights of those with |w| > threshold, at most
// `indices.size()` of them (the largest by |w| when there are more). Returns the count. Uses
// `scratch` (size >= weights.size()) and allocates nothing.
int SelectActiveTargets(std::span<const float> weights, float threshold, std::span<int> scratch,
                        std::span<int> indices, std::span<float> active_weights);

}  // namespace facecast::viewer
