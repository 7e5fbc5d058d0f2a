#include "facecast/viewer/avatar_state.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

namespace facecast::viewer {

glm::mat4 HeadPoseTransform(const HeadPose& pose, const HeadPose& reference, const glm::vec3& pivot,
                            float units_per_metre, float max_offset_m) {
  const glm::quat q = glm::normalize(glm::quat(pose.rotation_wxyz[0], pose.rotation_wxyz[1],
                                               pose.rotation_wxyz[2], pose.rotation_wxyz[3]));
  // Conjugating by a half turn about +y maps the participant's frame (facing -z) onto the avatar's
  // (facing +z): x and z components of the rotation axis flip sign, y stays.
  const glm::quat turned(q.w, -q.x, q.y, -q.z);
  glm::vec3 offset(pose.position_m[0] - reference.position_m[0],
                   pose.position_m[1] - reference.position_m[1],
                   pose.position_m[2] - reference.position_m[2]);
  offset = glm::clamp(offset, glm::vec3(-max_offset_m), glm::vec3(max_offset_m));
  offset = glm::vec3(-offset.x, offset.y, -offset.z) * units_per_metre;
  return glm::translate(glm::mat4(1.0f), pivot + offset) * glm::mat4_cast(turned) *
         glm::translate(glm::mat4(1.0f), -pivot);
}

AvatarState::AvatarState(const AvatarAsset& asset)
    : asset_(&asset),
      target_weights_(static_cast<std::size_t>(asset.target_count), 0.0f),
      world_(asset.nodes.size(), glm::mat4(1.0f)) {
  for (const Mesh& mesh : asset.meshes) {
    std::copy(mesh.default_weights.begin(), mesh.default_weights.end(),
              target_weights_.begin() + mesh.first_target);
  }
  std::size_t total = 0;
  for (const Skin& skin : asset.skins) {
    joint_first_.push_back(total);
    total += skin.joints.size();
  }
  joint_first_.push_back(total);
  joints_.assign(total, glm::mat4(1.0f));
}

namespace {
// `rotation` about the origin of `world` (a joint's position), applied after it.
glm::mat4 TurnedAboutItself(const glm::quat& rotation, const glm::mat4& world) {
  const glm::vec3 at(world[3]);
  return glm::translate(glm::mat4(1.0f), at) * glm::mat4_cast(rotation) *
         glm::translate(glm::mat4(1.0f), -at) * world;
}
}  // namespace

void AvatarState::Update(const glm::mat4& placement) {
  const glm::quat none(1.0f, 0.0f, 0.0f, 0.0f);
  const glm::quat neck =
      asset_->neck_joint >= 0 ? glm::slerp(none, head_rotation_, kNeckShare) : none;
  const glm::quat head = head_rotation_ * glm::inverse(neck);
  for (int n : asset_->node_order) {
    const Node& node = asset_->nodes[static_cast<std::size_t>(n)];
    const glm::mat4& parent =
        node.parent >= 0 ? world_[static_cast<std::size_t>(node.parent)] : placement;
    glm::mat4& world = world_[static_cast<std::size_t>(n)];
    world = parent * node.LocalMatrix();
    if (n == asset_->neck_joint) world = TurnedAboutItself(neck, world);
    if (n == asset_->head_joint) world = TurnedAboutItself(head, world);
    if (n == asset_->vrm.left_eye) world = world * glm::mat4_cast(left_eye_rotation_);
    if (n == asset_->vrm.right_eye) world = world * glm::mat4_cast(right_eye_rotation_);
  }
  for (std::size_t s = 0; s < asset_->skins.size(); ++s) {
    const Skin& skin = asset_->skins[s];
    for (std::size_t j = 0; j < skin.joints.size(); ++j) {
      joints_[joint_first_[s] + j] =
          world_[static_cast<std::size_t>(skin.joints[j])] * skin.inverse_bind[j];
    }
  }
}

std::span<const glm::mat4> AvatarState::JointMatrices(int skin) const {
  const auto s = static_cast<std::size_t>(skin);
  return std::span<const glm::mat4>(joints_).subspan(joint_first_[s],
                                                     joint_first_[s + 1] - joint_first_[s]);
}

void MorphCpu(const Primitive& primitive, std::span<const float> weights,
              std::span<glm::vec3> positions, std::span<glm::vec3> normals) {
  const std::size_t n = primitive.vertex_count();
  FACECAST_CHECK(positions.size() >= n && normals.size() >= n);
  FACECAST_CHECK(weights.size() >= primitive.position_deltas.size());
  std::copy(primitive.positions.begin(), primitive.positions.end(), positions.begin());
  std::copy(primitive.normals.begin(), primitive.normals.end(), normals.begin());
  for (std::size_t t = 0; t < primitive.position_deltas.size(); ++t) {
    const float w = weights[t];
    if (w == 0.0f) continue;
    const glm::vec3* dp = primitive.position_deltas[t].data();
    const glm::vec3* dn = primitive.normal_deltas[t].data();
    for (std::size_t v = 0; v < n; ++v) {
      positions[v] += w * dp[v];
      normals[v] += w * dn[v];
    }
  }
  for (std::size_t v = 0; v < n; ++v) {
    const float length = glm::length(normals[v]);
    if (length > 0.0f) normals[v] /= length;
  }
}

void SkinCpu(const Primitive& primitive, std::span<const glm::mat4> joint_matrices,
             std::span<glm::vec3> positions, std::span<glm::vec3> normals) {
  if (primitive.joints.empty()) return;
  for (std::size_t v = 0; v < primitive.vertex_count(); ++v) {
    glm::mat4 m(0.0f);
    for (int k = 0; k < 4; ++k)
      m += primitive.joint_weights[v][k] * joint_matrices[primitive.joints[v][k]];
    positions[v] = glm::vec3(m * glm::vec4(positions[v], 1.0f));
    const glm::vec3 n = glm::mat3(m) * normals[v];
    const float length = glm::length(n);
    normals[v] = length > 0.0f ? n / length : n;
  }
}

int SelectActiveTargets(std::span<const float> weights, float threshold, std::span<int> scratch,
                        std::span<int> indices, std::span<float> active_weights) {
  FACECAST_CHECK(scratch.size() >= weights.size());
  FACECAST_CHECK(active_weights.size() >= indices.size());
  std::size_t count = 0;
  for (std::size_t t = 0; t < weights.size(); ++t) {
    if (std::fabs(weights[t]) > threshold) scratch[count++] = static_cast<int>(t);
  }
  if (count > indices.size()) {
    // More targets than a draw can blend: keep the strongest.
    std::nth_element(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(indices.size()),
                     scratch.begin() + static_cast<std::ptrdiff_t>(count), [&](int a, int b) {
                       return std::fabs(weights[static_cast<std::size_t>(a)]) >
                              std::fabs(weights[static_cast<std::size_t>(b)]);
                     });
    count = indices.size();
  }
  for (std::size_t i = 0; i < count; ++i) {
    indices[i] = scratch[i];
    active_weights[i] = weights[static_cast<std::size_t>(scratch[i])];
  }
  return static_cast<int>(count);
}

}  // namespace facecast::viewer
