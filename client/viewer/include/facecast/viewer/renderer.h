// OpenGL 3.3 core rendering of avatars. Every call needs the GL context current on the calling
// thread that was current at Create(); GpuAvatar objects must be destroyed before their Renderer,
// with the same context current.
//
// Morphing on the GPU: each primitive's target deltas live in a texture buffer (RGBA32F, two texels
// per target and vertex: position delta, normal delta); per draw the CPU selects the targets with
// non-zero weight (at most kMaxActiveTargets, the strongest first when there are more) and the vertex
// shader blends only those. Morphing on the CPU (the benchmark's baseline, and the reference the
// GPU path is tested against): MorphCpu into a preallocated array, uploaded with glBufferSubData.
// Skins (at most kMaxJoints joints) are applied in the vertex shader in both modes.
//
// Shading: base colour factor x base-colour texture, Lambert key light plus a sky/ground ambient and a
// small Blinn specular; no culling (double-sided). Draw() and DrawLabel() allocate nothing.
#pragma once

#include <memory>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "facecast/shared/status.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/label_text.h"

namespace facecast::viewer {

enum class MorphMode { kGpu, kCpu };

inline constexpr int kMaxActiveTargets = 128;
inline constexpr int kMaxJoints = 64;

struct ViewParams {
  glm::mat4 view{1.0f};
  glm::mat4 projection{1.0f};
  glm::vec3 eye{0.0f, 0.0f, 3.0f};
};

class GpuAvatar;

class Renderer {
 public:
  // Compiles the shaders; errors carry the GLSL log.
  static Result<std::unique_ptr<Renderer>> Create();
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Uploads geometry, morph deltas and textures. The asset must outlive the GpuAvatar.
  Result<std::unique_ptr<GpuAvatar>> Upload(const AvatarAsset& asset);

  void BeginFrame(int width, int height, const glm::vec3& clear_colour);
  void Draw(GpuAvatar& avatar, const AvatarState& state, const ViewParams& view, MorphMode mode);
  // Text centred on `centre_px` (pixels, origin top-left) over a dark box.
  void DrawLabel(std::string_view text, const glm::vec2& centre_px, float scale, const glm::vec4& colour);

 private:
  Renderer() = default;
  struct Programs;
  std::unique_ptr<Programs> gl_;
  LabelBuilder labels_;
  std::vector<LabelVertex> label_vertices_;
  int width_ = 1;
  int height_ = 1;
};

class GpuAvatar {
 public:
  ~GpuAvatar();
  GpuAvatar(const GpuAvatar&) = delete;
  GpuAvatar& operator=(const GpuAvatar&) = delete;
  const AvatarAsset& asset() const { return *asset_; }

 private:
  friend class Renderer;
  explicit GpuAvatar(const AvatarAsset& asset) : asset_(&asset) {}
  struct PrimitiveGl {
    const Primitive* primitive = nullptr;
    unsigned vao_static = 0;   // Bind-pose attributes (GPU morphing).
    unsigned vao_dynamic = 0;  // CPU-morphed positions and normals.
    unsigned vbo_static = 0;
    unsigned vbo_dynamic = 0;
    unsigned ibo = 0;
    unsigned morph_buffer = 0;
    unsigned morph_texture = 0;
    int index_count = 0;
    int target_count = 0;
    std::vector<glm::vec3> cpu_positions;  // Scratch for CPU morphing, sized at upload.
    std::vector<glm::vec3> cpu_normals;
    std::vector<float> cpu_interleaved;
  };
  struct MeshGl {
    std::vector<PrimitiveGl> primitives;
  };
  const AvatarAsset* asset_;
  std::vector<MeshGl> meshes_;
  std::vector<unsigned> textures_;  // Per asset image (0 when empty).
  // Per-draw scratch for target selection.
  std::vector<int> select_scratch_;
  std::vector<int> active_indices_;
  std::vector<float> active_weights_;
};

}  // namespace facecast::viewer
