// facecast::gltf, the project's one glTF reader: a glTF 2.0 avatar (.gltf with its files, or .glb)
// turned into a GPU-free model: the node hierarchy, triangle meshes with their morph targets
// (POSITION and NORMAL deltas), materials and decoded base-colour images, skins, and a report of
// the extensions the file uses. Loading needs no GL context; the viewer's renderer uploads an
// AvatarAsset as is, and capture/face's LoadGltfHead reads a head from one. Compressed files
// (EXT_meshopt_compression, KHR_draco_mesh_compression) and WebP textures are decoded on load
// (shared/gltf/README.md).
//
// Every error names the file and the problem ("a.glb: mesh 'Face' primitive 0: index 7031 out of
// range (2694 vertices)"); a file that requires an extension we do not implement is refused by
// name. Thread-safety: a loaded asset is immutable and may be shared between threads.
#pragma once

#include <cstdint>
#include <filesystem>
#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_precision.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/gltf/vrm.h"
#include "facecast/shared/status.h"

namespace facecast::gltf {

struct Primitive {
  std::vector<glm::vec3> positions;  // Object space of the owning node, glTF units (metres).
  std::vector<glm::vec3> normals;    // Unit length; computed from the faces when the file has none.
  std::vector<glm::vec2> uvs;        // TEXCOORD_0, or empty.
  // COLOR_0 (linear RGBA; alpha 1 where the file has RGB), multiplied with the base colour as the
  // specification says; empty when the file has none.
  std::vector<glm::vec4> colors;
  std::vector<std::uint32_t> indices;  // Triangle list (strips and fans are converted).
  // Skinning (JOINTS_0 / WEIGHTS_0), empty when the primitive is not skinned. Joint numbers index
  // the owning node's Skin::joints.
  std::vector<glm::u16vec4> joints;
  std::vector<glm::vec4> joint_weights;
  // Morph targets: [target][vertex]. A target without NORMAL deltas has zeros there.
  std::vector<std::vector<glm::vec3>> position_deltas;
  std::vector<std::vector<glm::vec3>> normal_deltas;
  int material = -1;  // Index into AvatarAsset::materials, or -1 for the default grey.
  std::size_t vertex_count() const { return positions.size(); }
};

struct Mesh {
  std::string name;
  std::vector<Primitive> primitives;
  // One name per morph target (shared by all primitives, as glTF requires):
  // mesh.extras.targetNames, else the POSITION accessor's name, else "target<i>".
  std::vector<std::string> target_names;
  std::vector<float> default_weights;  // mesh.weights, or zeros.
  int first_target = 0;  // Offset of this mesh's targets in the avatar-wide weight array.
};

enum class AlphaMode { kOpaque, kMask, kBlend };

struct Material {
  std::string name;
  glm::vec4 base_color_factor{1.0f};
  int base_color_image = -1;  // Index into AvatarAsset::images, or -1.
  AlphaMode alpha_mode = AlphaMode::kOpaque;
  float alpha_cutoff = 0.5f;  // MASK: fragments with alpha below are not drawn.
  bool double_sided = false;
  bool unlit = false;  // KHR_materials_unlit: base colour only, no shading.
  // KHR_materials_specular / clearcoat, folded into one specular strength for a Blinn-Phong
  // highlight (1 = the renderer's default; skin's specularFactor is usually below 1).
  float specular = 1.0f;
};

// What the reader did with one extension the file lists (extensionsUsed).
enum class ExtensionUse {
  kUsed,          // Decoded or applied as the specification says.
  kApproximated,  // Applied in a simpler form (see the viewer README's table).
  kIgnored,       // Not applied; the model still loads (a warning says what is lost).
};
struct ExtensionReport {
  std::string name;
  bool required = false;
  ExtensionUse use = ExtensionUse::kIgnored;
  std::string note;  // What was done, e.g. "12 bufferViews decoded".
};
const char* ExtensionUseName(ExtensionUse use);

struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgba;  // width * height * 4 bytes, top row first.
};

struct Skin {
  std::string name;
  std::vector<int> joints;              // Node indices.
  std::vector<glm::mat4> inverse_bind;  // One per joint (identity when the file has none).
};

struct Node {
  std::string name;
  int parent = -1;
  std::vector<int> children;
  // The local transform: matrix when the file gives one, else T * R * S.
  glm::vec3 translation{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
  glm::vec3 scale{1.0f};
  bool has_matrix = false;
  glm::mat4 matrix{1.0f};
  int mesh = -1;
  int skin = -1;
  glm::mat4 LocalMatrix() const;
};

struct AvatarAsset {
  std::string source;  // The path it was loaded from, for messages.
  std::vector<Node> nodes;
  std::vector<int> roots;       // Root nodes of the displayed scene.
  std::vector<int> node_order;  // Every reachable node, parents before children.
  std::vector<Mesh> meshes;
  std::vector<Material> materials;
  std::vector<Image> images;
  std::vector<Skin> skins;
  int target_count = 0;  // All morph targets of all meshes (see Mesh::first_target).
  // Bind-pose bounds of the vertices triangles use, in scene space (skinned meshes as their joints
  // place them).
  glm::vec3 bounds_min{0.0f};
  glm::vec3 bounds_max{0.0f};
  // A rigged avatar's head and neck joints (HeadRig below), or -1; and the bind-pose bounds of the
  // vertices the head joint (or a joint under it) moves most: the face, for framing a full body.
  // Without a head joint the face bounds are the whole bounds.
  int head_joint = -1;
  int neck_joint = -1;
  glm::vec3 face_min{0.0f};
  glm::vec3 face_max{0.0f};
  // A VRM avatar's expressions and humanoid (vrm.h); vrm.present() is false for plain glTF. The
  // humanoid's head and neck are head_joint and neck_joint above.
  Vrm vrm;
  // Every extension in extensionsUsed (and extensionsRequired), in file order, with what was done.
  std::vector<ExtensionReport> extensions;
  // Things the model lost in loading (an undecodable texture, ...), one line each; also logged.
  std::vector<std::string> warnings;

  // "mesh/target" for the avatar-wide target index, for reports.
  std::string TargetLabel(int target) const;
  // The mesh that owns an avatar-wide target index.
  int MeshOfTarget(int target) const;
  // Node index by exact name, or -1.
  int FindNode(std::string_view name) const;
  // The load report: one line per extension ("EXT_meshopt_compression (required): used, 14
  // bufferViews decoded"), then the warnings; "no extensions" when the file lists none.
  std::string LoadReport() const;
};

// The head and neck joints: a VRM's humanoid head and neck bones (AvatarAsset::vrm), else those of
// a skin, found by name: a joint node whose name, lower-cased, with any "prefix:" (mixamorig:Head)
// and any "prefix_" (J_Bip_C_Head, CC_Base_Head, Bip01_Head) removed, is "head" or "neck" ("neck1"
// when there is no "neck"). Returns {head, neck} node indices, -1 when absent.
struct HeadRig {
  int head = -1;
  int neck = -1;
};
HeadRig FindHeadRig(const AvatarAsset& asset);

struct LoadOptions {
  bool decode_images = true;  // false: skip texture images (materials keep their factors).
};

// The glTF extensions that a file may list in extensionsRequired and still load. Any other required
// extension is refused by name.
std::span<const std::string_view> SupportedRequiredExtensions();

Result<AvatarAsset> LoadAvatarAsset(const std::filesystem::path& path,
                                    const LoadOptions& options = {});
// From bytes already in memory; `source` names them in errors, `base_dir` resolves relative URIs.
Result<AvatarAsset> ParseAvatarAsset(std::string_view bytes, const std::string& source,
                                     const std::filesystem::path& base_dir,
                                     const LoadOptions& options = {});

}  // namespace facecast::gltf
