// glTF avatar writer (tinygltf) and the ARKit-named glTF head, read by facecast::gltf.
#include "facecast/capture/face/gltf_avatar.h"

#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "facecast/capture/face/face_generator.h"
#include "facecast/gltf/avatar_asset.h"
#include "facecast/shared/files.h"
#include "facecast/shared/log.h"

namespace facecast::capture::face {
namespace {

class GltfBuilder {
 public:
  explicit GltfBuilder(tinygltf::Model* model) : model_(model) { model_->buffers.resize(1); }

  // Appends `count` elements of `components` floats; returns the accessor index.
  int AddFloats(const float* data, std::size_t count, int components, int type, bool min_max,
                int target) {
    int view = AddView(data, count * components * sizeof(float), target);
    tinygltf::Accessor a;
    a.bufferView = view;
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.count = count;
    a.type = type;
    if (min_max) {
      a.minValues.assign(components, 1e30);
      a.maxValues.assign(components, -1e30);
      for (std::size_t i = 0; i < count; ++i) {
        for (int c = 0; c < components; ++c) {
          double v = data[i * components + c];
          a.minValues[c] = std::min(a.minValues[c], v);
          a.maxValues[c] = std::max(a.maxValues[c], v);
        }
      }
    }
    model_->accessors.push_back(a);
    return static_cast<int>(model_->accessors.size() - 1);
  }

  // A morph target's deltas as a sparse accessor: zeros but at the vertices in `moving` (a view
  // of their indices from AddSparseIndices, shared by a target's POSITION and NORMAL), whose
  // values are stored. Most targets move a small part of the mesh.
  int AddSparseVec3(const std::vector<Eigen::Vector3f>& deltas,
                    const std::vector<std::uint32_t>& moving, int indices_view,
                    int index_component_type, bool min_max) {
    std::vector<Eigen::Vector3f> values;
    values.reserve(moving.size());
    for (std::uint32_t v : moving) values.push_back(deltas[v]);
    tinygltf::Accessor a;
    a.bufferView = -1;
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.count = deltas.size();
    a.type = TINYGLTF_TYPE_VEC3;
    if (min_max) {
      a.minValues.assign(3, 0.0);  // The vertices that do not move count as zeros.
      a.maxValues.assign(3, 0.0);
      for (const Eigen::Vector3f& d : values) {
        for (int c = 0; c < 3; ++c) {
          a.minValues[c] = std::min(a.minValues[c], static_cast<double>(d[c]));
          a.maxValues[c] = std::max(a.maxValues[c], static_cast<double>(d[c]));
        }
      }
    }
    a.sparse.isSparse = true;
    a.sparse.count = static_cast<int>(moving.size());
    a.sparse.indices.bufferView = indices_view;
    a.sparse.indices.byteOffset = 0;
    a.sparse.indices.componentType = index_component_type;
    a.sparse.values.bufferView = AddView(values.data(), values.size() * sizeof(Eigen::Vector3f), 0);
    a.sparse.values.byteOffset = 0;
    model_->accessors.push_back(a);
    return static_cast<int>(model_->accessors.size() - 1);
  }
  // The view of sparse indices (unsigned short when the mesh allows it); sets the component type.
  int AddSparseIndices(const std::vector<std::uint32_t>& moving, std::size_t vertex_count,
                       int* component_type) {
    if (vertex_count <= 65536) {
      std::vector<std::uint16_t> small(moving.begin(), moving.end());
      *component_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
      return AddView(small.data(), small.size() * sizeof(std::uint16_t), 0);
    }
    *component_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    return AddView(moving.data(), moving.size() * sizeof(std::uint32_t), 0);
  }

  int AddBytes(const std::vector<std::uint8_t>& data, std::size_t count, int components, int type) {
    int view = AddView(data.data(), data.size(), TINYGLTF_TARGET_ARRAY_BUFFER);
    tinygltf::Accessor a;
    a.bufferView = view;
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
    a.count = count;
    a.type = type;
    (void)components;
    model_->accessors.push_back(a);
    return static_cast<int>(model_->accessors.size() - 1);
  }

  int AddIndices(const std::vector<std::uint32_t>& indices, std::size_t vertex_count) {
    int view = AddView(indices.data(), indices.size() * sizeof(std::uint32_t),
                       TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    tinygltf::Accessor a;
    a.bufferView = view;
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    a.count = indices.size();
    a.type = TINYGLTF_TYPE_SCALAR;
    a.minValues = {0.0};
    a.maxValues = {static_cast<double>(vertex_count - 1)};
    model_->accessors.push_back(a);
    return static_cast<int>(model_->accessors.size() - 1);
  }

 private:
  int AddView(const void* data, std::size_t bytes, int target) {
    std::vector<unsigned char>& buf = model_->buffers[0].data;
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = buf.size();
    v.byteLength = bytes;
    v.target = target;  // 0: none (sparse indices and values, inverse bind matrices).
    const auto* p = static_cast<const unsigned char*>(data);
    buf.insert(buf.end(), p, p + bytes);
    while (buf.size() % 4 != 0) buf.push_back(0);
    model_->bufferViews.push_back(v);
    return static_cast<int>(model_->bufferViews.size() - 1);
  }
  tinygltf::Model* model_;
};

const float* Floats(const std::vector<Eigen::Vector3f>& v) {
  return v.empty() ? nullptr : v[0].data();
}

float SrgbToLinear(float c) {
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// World matrices of every node of the scene the reader kept (parents before children).
std::vector<glm::mat4> WorldMatrices(const gltf::AvatarAsset& asset) {
  std::vector<glm::mat4> world(asset.nodes.size(), glm::mat4(1.0f));
  for (int n : asset.node_order) {
    const gltf::Node& node = asset.nodes[static_cast<std::size_t>(n)];
    world[static_cast<std::size_t>(n)] =
        (node.parent >= 0 ? world[static_cast<std::size_t>(node.parent)] : glm::mat4(1.0f)) *
        node.LocalMatrix();
  }
  return world;
}

Eigen::Vector3f ToEigen(const glm::vec3& v) { return {v.x, v.y, v.z}; }

// One morph target: sparse POSITION and NORMAL deltas over the vertices that move (dense when
// none does: a sparse accessor needs at least one element).
std::map<std::string, int> AddTarget(const std::vector<Eigen::Vector3f>& deltas,
                                     const std::vector<Eigen::Vector3f>& normal_deltas,
                                     GltfBuilder* b) {
  std::vector<std::uint32_t> moving;
  for (std::size_t v = 0; v < deltas.size(); ++v) {
    if (!deltas[v].isZero(0.0f)) moving.push_back(static_cast<std::uint32_t>(v));
  }
  std::map<std::string, int> target;
  if (moving.empty()) {
    target["POSITION"] = b->AddFloats(Floats(deltas), deltas.size(), 3, TINYGLTF_TYPE_VEC3, true,
                                      TINYGLTF_TARGET_ARRAY_BUFFER);
    target["NORMAL"] = b->AddFloats(Floats(normal_deltas), deltas.size(), 3, TINYGLTF_TYPE_VEC3,
                                    false, TINYGLTF_TARGET_ARRAY_BUFFER);
    return target;
  }
  int type = 0;
  const int indices = b->AddSparseIndices(moving, deltas.size(), &type);
  target["POSITION"] = b->AddSparseVec3(deltas, moving, indices, type, true);
  target["NORMAL"] = b->AddSparseVec3(normal_deltas, moving, indices, type, false);
  return target;
}

// Displacement targets with their normal deltas (normals of the moved mesh minus the neutral's,
// zero where a vertex does not move), appended to `prim`.
void AddTargets(const std::vector<Eigen::Vector3f>& positions,
                const std::vector<Eigen::Vector3f>& neutral_normals,
                const std::vector<std::uint32_t>& indices,
                const std::vector<const std::vector<Eigen::Vector3f>*>& deltas, GltfBuilder* b,
                tinygltf::Primitive* prim) {
  const std::size_t n = positions.size();
  std::vector<Eigen::Vector3f> moved(n), normals, normal_delta(n);
  for (const std::vector<Eigen::Vector3f>* d : deltas) {
    for (std::size_t v = 0; v < n; ++v) moved[v] = positions[v] + (*d)[v];
    ComputeNormals(moved, indices, &normals);
    for (std::size_t v = 0; v < n; ++v) {
      normal_delta[v] = (*d)[v].isZero(0.0f) ? Eigen::Vector3f::Zero()
                                             : Eigen::Vector3f(normals[v] - neutral_normals[v]);
    }
    prim->targets.push_back(AddTarget(*d, normal_delta, b));
  }
}

// The parts, their materials and the rig (gltf_avatar.h, GltfAvatarOptions::parts).
void AddParts(const GltfAvatarOptions& options, GltfBuilder* b, tinygltf::Model* gltf) {
  // Nodes: 0 the face, 1..P the parts, then the joints chest, neck, head.
  const int part_count = static_cast<int>(options.parts.size());
  const int chest = 1 + part_count, neck = chest + 1, head = chest + 2;
  const Eigen::Vector3f neck_at(0.0f, -0.105f, -0.012f);
  tinygltf::Node face;
  face.name = "face";
  face.mesh = 0;
  gltf->nodes.push_back(face);
  std::vector<int> on_head = {0}, roots = {chest};
  for (int i = 0; i < part_count; ++i) {
    const AvatarPart& part = options.parts[static_cast<std::size_t>(i)];
    const std::size_t n = part.positions.size();
    Eigen::Vector3f base = Eigen::Vector3f::Constant(1e-3f);
    for (const Eigen::Vector3f& c : part.colors) base = base.cwiseMax(c);
    std::vector<Eigen::Vector3f> tint(n);
    for (std::size_t v = 0; v < n; ++v)
      tint[v] = part.colors[v].cwiseQuotient(base).cwiseMin(1.0f).cwiseMax(0.0f);
    tinygltf::Material mat;
    mat.name = options.name + "_" + part.name;
    mat.pbrMetallicRoughness.baseColorFactor = {base.x(), base.y(), base.z(), 1.0};
    mat.pbrMetallicRoughness.metallicFactor = 0.0;
    mat.pbrMetallicRoughness.roughnessFactor = part.roughness;
    gltf->materials.push_back(mat);

    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    prim.attributes["POSITION"] = b->AddFloats(Floats(part.positions), n, 3, TINYGLTF_TYPE_VEC3,
                                               true, TINYGLTF_TARGET_ARRAY_BUFFER);
    prim.attributes["NORMAL"] = b->AddFloats(Floats(part.normals), n, 3, TINYGLTF_TYPE_VEC3, false,
                                             TINYGLTF_TARGET_ARRAY_BUFFER);
    prim.attributes["COLOR_0"] =
        b->AddFloats(Floats(tint), n, 3, TINYGLTF_TYPE_VEC3, false, TINYGLTF_TARGET_ARRAY_BUFFER);
    const bool skinned = !part.head_share.empty();
    if (skinned) {
      // head_share 1 = the head joint, 0.5 = the neck, 0 = the chest.
      std::vector<std::uint8_t> joints(4 * n, 0);
      std::vector<float> weights(4 * n, 0.0f);
      for (std::size_t v = 0; v < n; ++v) {
        const float h = std::clamp(part.head_share[v], 0.0f, 1.0f);
        joints[4 * v] = 0;
        joints[4 * v + 1] = 1;
        joints[4 * v + 2] = 2;
        weights[4 * v] = h < 0.5f ? 1.0f - 2.0f * h : 0.0f;
        weights[4 * v + 1] = h < 0.5f ? 2.0f * h : 2.0f - 2.0f * h;
        weights[4 * v + 2] = h < 0.5f ? 0.0f : 2.0f * h - 1.0f;
      }
      prim.attributes["JOINTS_0"] = b->AddBytes(joints, n, 4, TINYGLTF_TYPE_VEC4);
      prim.attributes["WEIGHTS_0"] = b->AddFloats(weights.data(), n, 4, TINYGLTF_TYPE_VEC4, false,
                                                  TINYGLTF_TARGET_ARRAY_BUFFER);
    }
    prim.indices = b->AddIndices(part.indices, n);
    prim.material = static_cast<int>(gltf->materials.size() - 1);
    std::vector<const std::vector<Eigen::Vector3f>*> deltas;
    tinygltf::Value::Array names;
    for (std::size_t t = 0; t < part.targets.size(); ++t) {
      deltas.push_back(&part.targets[t]);
      names.emplace_back(part.target_names[t]);
    }
    AddTargets(part.positions, part.normals, part.indices, deltas, b, &prim);

    tinygltf::Mesh mesh;
    mesh.name = options.name + "_" + part.name;
    mesh.primitives.push_back(prim);
    if (!prim.targets.empty()) {
      mesh.weights.assign(prim.targets.size(), 0.0);
      tinygltf::Value::Object extras;
      extras["targetNames"] = tinygltf::Value(names);
      mesh.extras = tinygltf::Value(extras);
    }
    gltf->meshes.push_back(mesh);
    tinygltf::Node node;
    node.name = part.name;
    node.mesh = static_cast<int>(gltf->meshes.size() - 1);
    if (skinned) {
      node.skin = 0;
      roots.push_back(static_cast<int>(gltf->nodes.size()));
    } else {
      on_head.push_back(static_cast<int>(gltf->nodes.size()));
    }
    gltf->nodes.push_back(node);
  }
  tinygltf::Node chest_node, neck_node, head_node;
  chest_node.name = "chest";
  chest_node.children = {neck};
  neck_node.name = "neck";
  neck_node.translation = {neck_at.x(), neck_at.y(), neck_at.z()};
  neck_node.children = {head};
  head_node.name = "head";
  head_node.translation = {-neck_at.x(), -neck_at.y(), -neck_at.z()};
  head_node.children = on_head;
  gltf->nodes.push_back(chest_node);
  gltf->nodes.push_back(neck_node);
  gltf->nodes.push_back(head_node);
  // Inverse bind matrices (column-major): the joints' rest positions undone.
  std::vector<float> ibm(std::size_t{3} * 16, 0.0f);
  for (std::size_t j = 0; j < 3; ++j) {
    for (std::size_t k = 0; k < 4; ++k) ibm[16 * j + 5 * k] = 1.0f;
  }
  ibm[16 + 12] = -neck_at.x();
  ibm[16 + 13] = -neck_at.y();
  ibm[16 + 14] = -neck_at.z();
  tinygltf::Skin skin;
  skin.name = "neck_and_head";
  skin.joints = {chest, neck, head};
  skin.skeleton = chest;
  skin.inverseBindMatrices = b->AddFloats(ibm.data(), 3, 16, TINYGLTF_TYPE_MAT4, false, 0);
  gltf->skins.push_back(skin);
  tinygltf::Scene scene;
  scene.name = options.name;
  scene.nodes = roots;
  gltf->scenes.push_back(scene);
}

}  // namespace

Result<std::string> EncodeGlbAvatar(const FaceModel& model, const GltfAvatarOptions& options) {
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(model));
  tinygltf::Model gltf;
  gltf.asset.version = "2.0";
  gltf.asset.generator = "facecast-capture make-face";
  GltfBuilder b(&gltf);
  const FaceMesh& mesh = model.neutral;
  const std::size_t n = mesh.positions.size();

  // COLOR_0 multiplies baseColorFactor (glTF 2.0 spec): store albedo / skin, clamped to [0, 1].
  std::vector<Eigen::Vector3f> tint(n);
  for (std::size_t v = 0; v < n; ++v) {
    tint[v] = mesh.colors[v].cwiseQuotient(options.skin).cwiseMin(1.0f).cwiseMax(0.0f);
  }
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = b.AddFloats(Floats(mesh.positions), n, 3, TINYGLTF_TYPE_VEC3, true,
                                            TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["NORMAL"] = b.AddFloats(Floats(mesh.normals), n, 3, TINYGLTF_TYPE_VEC3, false,
                                          TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["TEXCOORD_0"] = b.AddFloats(mesh.uvs[0].data(), n, 2, TINYGLTF_TYPE_VEC2, false,
                                              TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["COLOR_0"] =
      b.AddFloats(Floats(tint), n, 3, TINYGLTF_TYPE_VEC3, false, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.indices = b.AddIndices(mesh.indices, n);
  prim.material = 0;

  tinygltf::Value::Array names;
  std::vector<Eigen::Vector3f> moved(n), normals, normal_delta(n);
  for (int c = 0; c < kChannelCount; ++c) {
    if (!model.has_expression[c]) continue;
    for (std::size_t v = 0; v < n; ++v) moved[v] = mesh.positions[v] + model.expressions[c][v];
    ComputeNormals(moved, mesh.indices, &normals);
    for (std::size_t v = 0; v < n; ++v) {
      normal_delta[v] = model.expressions[c][v].isZero(0.0f)
                            ? Eigen::Vector3f::Zero()
                            : Eigen::Vector3f(normals[v] - mesh.normals[v]);
    }
    prim.targets.push_back(AddTarget(model.expressions[c], normal_delta, &b));
    names.emplace_back(std::string(kChannels[c].name));
  }

  tinygltf::Mesh gmesh;
  gmesh.name = options.name;
  gmesh.primitives.push_back(prim);
  gmesh.weights.assign(prim.targets.size(), 0.0);
  tinygltf::Value::Object extras;
  extras["targetNames"] = tinygltf::Value(names);
  gmesh.extras = tinygltf::Value(extras);
  gltf.meshes.push_back(gmesh);

  tinygltf::Material mat;
  mat.name = options.name + "_skin";
  mat.pbrMetallicRoughness.baseColorFactor = {options.skin.x(), options.skin.y(), options.skin.z(),
                                              1.0};
  mat.pbrMetallicRoughness.metallicFactor = 0.0;
  mat.pbrMetallicRoughness.roughnessFactor = 0.6;
  gltf.materials.push_back(mat);

  if (options.parts.empty()) {
    tinygltf::Node head;
    head.name = "head";
    head.mesh = 0;
    gltf.nodes.push_back(head);
    tinygltf::Scene scene;
    scene.name = options.name;
    scene.nodes = {0};
    gltf.scenes.push_back(scene);
  } else {
    AddParts(options, &b, &gltf);
  }
  gltf.defaultScene = 0;

  tinygltf::TinyGLTF writer;
  std::ostringstream out;
  if (!writer.WriteGltfSceneToStream(&gltf, out, false, true))
    return Status::Error("tinygltf could not serialise the avatar");
  return out.str();
}

Result<std::string> EncodeProjectAvatar(const FaceModel& generic, const std::string& name,
                                        std::uint64_t identity) {
  const FaceModel avatar = MakeAvatar(generic, identity);
  GltfAvatarOptions options;
  options.name = "facecast_face_" + name;
  options.skin = SkinTone(identity);
  AvatarPartsOptions parts;
  parts.identity = identity;
  parts.skin = options.skin;
  options.parts = BuildAvatarParts(generic, avatar, parts);
  return EncodeGlbAvatar(avatar, options);
}

Status WriteGlbAvatar(const FaceModel& model, const GltfAvatarOptions& options,
                      const std::filesystem::path& path) {
  Result<std::string> bytes = EncodeGlbAvatar(model, options);
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomically(path, *bytes);
}

Result<FaceModel> LoadFaceModelAny(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext != ".glb" && ext != ".gltf") return LoadFaceModel(path);
  Result<GltfHead> head = LoadGltfHead(path);
  if (!head.ok()) return head.status();
  FaceModel model = std::move(head->model);
  if (!head->texture.empty()) {
    // Per-vertex albedo: the texture at each vertex's uv (the renderer samples it per pixel).
    const cv::Mat& tex = head->texture;
    for (std::size_t v = 0; v < model.neutral.positions.size(); ++v) {
      const Eigen::Vector2f& uv = model.neutral.uvs[v];
      const float fu = uv.x() - std::floor(uv.x()), fv = uv.y() - std::floor(uv.y());
      const cv::Vec3f& t =
          tex.at<cv::Vec3f>(std::min(tex.rows - 1, static_cast<int>(fv * tex.rows)),
                            std::min(tex.cols - 1, static_cast<int>(fu * tex.cols)));
      model.neutral.colors[v] =
          model.neutral.colors[v].cwiseProduct(Eigen::Vector3f(t[0], t[1], t[2]));
    }
  }
  return model;
}

Result<GltfHead> LoadGltfHead(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext != ".glb" && ext != ".gltf")
    return Status::Error(path.string() + ": expected a glTF head (.glb or .gltf)");
  // The one glTF reader (facecast::gltf): accessors, skins, COLOR_0 and textures are read there.
  Result<gltf::AvatarAsset> loaded = gltf::LoadAvatarAsset(path);
  if (!loaded.ok()) return loaded.status();
  const gltf::AvatarAsset& asset = *loaded;
  const std::vector<glm::mat4> world_of = WorldMatrices(asset);
  // The primitive whose targets map to the most channels (the face, not the eyes or the teeth).
  int best_node = -1, best_primitive = -1, best_count = 0;
  for (int n : asset.node_order) {
    const gltf::Node& node = asset.nodes[static_cast<std::size_t>(n)];
    if (node.mesh < 0) continue;
    const gltf::Mesh& mesh = asset.meshes[static_cast<std::size_t>(node.mesh)];
    int count = 0;
    for (const std::string& name : mesh.target_names) count += FindChannel(name).has_value();
    for (int p = 0; p < static_cast<int>(mesh.primitives.size()); ++p) {
      if (count > best_count) best_count = count, best_node = n, best_primitive = p;
    }
  }
  if (best_node < 0)
    return Status::Error(path.string() + ": no mesh primitive with ARKit-named morph targets");
  const gltf::Node& node = asset.nodes[static_cast<std::size_t>(best_node)];
  const gltf::Mesh& mesh = asset.meshes[static_cast<std::size_t>(node.mesh)];
  const gltf::Primitive& prim = mesh.primitives[static_cast<std::size_t>(best_primitive)];
  const std::size_t n = prim.vertex_count();
  GltfHead head;
  FaceModel& out = head.model;
  // Per-vertex transform into the scene's frame. A skinned mesh ignores its node's transform (glTF
  // 2.0, 3.7.3): its vertices are placed by their joints, sum_k w_k * world(joint_k) * IBM_k, here
  // in the pose the file stores (the bind pose of an unanimated rig).
  std::vector<glm::mat4> vertex_world(n, world_of[static_cast<std::size_t>(best_node)]);
  if (node.skin >= 0 && !prim.joints.empty()) {
    const gltf::Skin& skin = asset.skins[static_cast<std::size_t>(node.skin)];
    std::vector<glm::mat4> joint(skin.joints.size());
    for (std::size_t j = 0; j < skin.joints.size(); ++j)
      joint[j] = world_of[static_cast<std::size_t>(skin.joints[j])] * skin.inverse_bind[j];
    for (std::size_t v = 0; v < n; ++v) {
      glm::mat4 sum(0.0f);
      float total = 0.0f;
      for (int c = 0; c < 4; ++c) {
        const float w = prim.joint_weights[v][c];
        if (w <= 0.0f) continue;
        sum += w * joint[prim.joints[v][c]];
        total += w;
      }
      if (total > 0.0f) vertex_world[v] = sum / total;
    }
    head.skinned = true;
    FACECAST_LOG_INFO("%s: skinned head, read through the skin's %zu joints", path.string().c_str(),
                      skin.joints.size());
  }
  out.neutral.positions.resize(n);
  for (std::size_t v = 0; v < n; ++v)
    out.neutral.positions[v] =
        ToEigen(glm::vec3(vertex_world[v] * glm::vec4(prim.positions[v], 1.0f)));
  out.neutral.indices = prim.indices;
  out.neutral.uvs.assign(n, Eigen::Vector2f::Zero());
  for (std::size_t v = 0; v < prim.uvs.size(); ++v)
    out.neutral.uvs[v] = Eigen::Vector2f(prim.uvs[v].x, prim.uvs[v].y);
  // A mirroring transform flips the winding; keep triangles counter-clockwise seen from outside.
  if (glm::determinant(glm::mat3(vertex_world.front())) < 0.0f) {
    for (std::size_t k = 0; k + 2 < out.neutral.indices.size(); k += 3)
      std::swap(out.neutral.indices[k + 1], out.neutral.indices[k + 2]);
  }
  ComputeNormals(out.neutral.positions, out.neutral.indices, &out.neutral.normals);
  // Albedo: the material's base colour factor (linear) times COLOR_0; the texture comes separately.
  Eigen::Vector3f base(0.8f, 0.6f, 0.5f);
  if (prim.material >= 0) {
    const gltf::Material& material = asset.materials[static_cast<std::size_t>(prim.material)];
    base = ToEigen(glm::vec3(material.base_color_factor));
    if (material.base_color_image >= 0) {
      const gltf::Image& im = asset.images[static_cast<std::size_t>(material.base_color_image)];
      head.texture.create(im.height, im.width, CV_32FC3);
      for (int y = 0; y < im.height; ++y) {
        for (int x = 0; x < im.width; ++x) {
          const std::uint8_t* px =
              &im.rgba[(static_cast<std::size_t>(y) * static_cast<std::size_t>(im.width) +
                        static_cast<std::size_t>(x)) *
                       4];
          head.texture.at<cv::Vec3f>(y, x) =
              cv::Vec3f(SrgbToLinear(px[0] / 255.0f), SrgbToLinear(px[1] / 255.0f),
                        SrgbToLinear(px[2] / 255.0f));
        }
      }
    }
  }
  // A material with no colour at all (white factor, no texture, no COLOR_0: facecap_plain) would
  // render a white head; as a test subject it gets the default skin tone instead.
  if (head.texture.empty() && prim.colors.empty() && base.isApprox(Eigen::Vector3f::Ones()))
    base = Eigen::Vector3f(0.8f, 0.6f, 0.5f);
  out.neutral.colors.assign(n, base.cwiseMax(0.0f).cwiseMin(1.0f));
  for (std::size_t v = 0; v < prim.colors.size(); ++v)
    out.neutral.colors[v] = out.neutral.colors[v].cwiseProduct(ToEigen(glm::vec3(prim.colors[v])));
  out.parts.assign(n, VertexPart::kSkin);
  for (auto& e : out.expressions) e.assign(n, Eigen::Vector3f::Zero());
  int used = 0;
  for (std::size_t t = 0; t < mesh.target_names.size(); ++t) {
    std::optional<int> channel = FindChannel(mesh.target_names[t]);
    if (!channel) continue;
    auto& expression = out.expressions[static_cast<std::size_t>(*channel)];
    for (std::size_t v = 0; v < n; ++v)
      expression[v] = ToEigen(glm::mat3(vertex_world[v]) * prim.position_deltas[t][v]);
    out.has_expression[static_cast<std::size_t>(*channel)] = true;
    ++used;
  }
  // Avatars come in any unit; the tracker and the camera work in metres on a human-sized head.
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (const auto& p : out.neutral.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const float width = hi.x() - lo.x();
  if (width > 0.0f && (width < 0.10f || width > 0.25f)) {
    const float scale = kNominalHeadWidthM / width;
    for (auto& p : out.neutral.positions) p *= scale;
    for (auto& e : out.expressions) {
      for (auto& d : e) d *= scale;
    }
    head.scale = scale;
    FACECAST_LOG_INFO("%s: head %.3g units wide, scaled by %.3g to %.2f m", path.string().c_str(),
                      width, scale, kNominalHeadWidthM);
  }
  FACECAST_LOG_INFO("%s: %d of %zu morph targets map to channels", path.string().c_str(), used,
                    mesh.target_names.size());
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(out));
  return head;
}

}  // namespace facecast::capture::face
