// glTF avatar writer and the ARKit-named glTF loader (tinygltf).
#include "facecast/capture/face/gltf_avatar.h"

#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstring>
#include <functional>
#include <limits>
#include <sstream>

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
    v.target = target;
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

// Reads a float VEC3/VEC2 accessor (tight or strided, not sparse) into `out`.
template <int N>
Status ReadAccessor(const tinygltf::Model& m, int index,
                    std::vector<Eigen::Matrix<float, N, 1>>* out, const std::string& what) {
  if (index < 0 || index >= static_cast<int>(m.accessors.size()))
    return Status::Error(what + ": bad accessor");
  const tinygltf::Accessor& a = m.accessors[index];
  const int type = N == 3 ? TINYGLTF_TYPE_VEC3 : TINYGLTF_TYPE_VEC2;
  if (a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || a.type != type) {
    return Status::Error(what + ": expected a float VEC" + std::to_string(N) + " accessor");
  }
  out->assign(a.count, Eigen::Matrix<float, N, 1>::Zero());
  if (a.bufferView < 0) return Status::Ok();  // All zeros (sparse-only accessors are not read).
  if (a.sparse.isSparse) return Status::Error(what + ": sparse accessors are not supported");
  const tinygltf::BufferView& v = m.bufferViews[a.bufferView];
  const tinygltf::Buffer& b = m.buffers[v.buffer];
  const std::size_t stride = v.byteStride ? v.byteStride : sizeof(float) * N;
  const std::size_t start = v.byteOffset + a.byteOffset;
  if (a.count > 0 && start + stride * (a.count - 1) + sizeof(float) * N > b.data.size()) {
    return Status::Error(what + ": accessor runs past its buffer");
  }
  for (std::size_t i = 0; i < a.count; ++i)
    std::memcpy((*out)[i].data(), &b.data[start + stride * i], sizeof(float) * N);
  return Status::Ok();
}

// Reads a VEC4 accessor of any component type into floats (normalised integers mapped to [0, 1]
// when `normalise`, else their integer values): JOINTS_0 and WEIGHTS_0.
Status ReadVec4(const tinygltf::Model& m, int index, bool normalise,
                std::vector<Eigen::Vector4f>* out, const std::string& what) {
  if (index < 0 || index >= static_cast<int>(m.accessors.size()))
    return Status::Error(what + ": bad accessor");
  const tinygltf::Accessor& a = m.accessors[index];
  if (a.type != TINYGLTF_TYPE_VEC4) return Status::Error(what + ": expected a VEC4 accessor");
  if (a.bufferView < 0 || a.sparse.isSparse)
    return Status::Error(what + ": sparse or bufferless accessors are not supported");
  const int size = tinygltf::GetComponentSizeInBytes(a.componentType);
  const tinygltf::BufferView& v = m.bufferViews[a.bufferView];
  const tinygltf::Buffer& b = m.buffers[v.buffer];
  const std::size_t stride = v.byteStride ? v.byteStride : 4 * size;
  const std::size_t start = v.byteOffset + a.byteOffset;
  if (a.count > 0 && start + stride * (a.count - 1) + 4 * size > b.data.size())
    return Status::Error(what + ": accessor runs past its buffer");
  out->assign(a.count, Eigen::Vector4f::Zero());
  for (std::size_t i = 0; i < a.count; ++i) {
    const unsigned char* q = &b.data[start + stride * i];
    for (int c = 0; c < 4; ++c) {
      const unsigned char* e = q + c * size;
      float value = 0.0f;
      switch (a.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT:
          std::memcpy(&value, e, 4);
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          value = normalise ? e[0] / 255.0f : e[0];
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          const unsigned u = e[0] | (e[1] << 8);
          value = normalise ? u / 65535.0f : static_cast<float>(u);
          break;
        }
        default:
          return Status::Error(what + ": unsupported component type");
      }
      (*out)[i][c] = value;
    }
  }
  return Status::Ok();
}

// Local transform of a node (matrix, or T * R * S).
Eigen::Matrix4d LocalMatrix(const tinygltf::Node& n) {
  if (n.matrix.size() == 16) {
    Eigen::Matrix4d local;
    for (int i = 0; i < 16; ++i) local.data()[i] = n.matrix[i];  // Column-major, as glTF.
    return local;
  }
  Eigen::Affine3d t = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3)
    t.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4)
    t.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2])
                 .normalized());
  if (n.scale.size() == 3) t.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return t.matrix();
}

// World matrices of every node (parents found from the children lists; roots at identity).
std::vector<Eigen::Matrix4d> WorldMatrices(const tinygltf::Model& m) {
  const int count = static_cast<int>(m.nodes.size());
  std::vector<int> parent(count, -1);
  for (int i = 0; i < count; ++i) {
    for (int c : m.nodes[i].children)
      if (c >= 0 && c < count) parent[c] = i;
  }
  std::vector<Eigen::Matrix4d> world(count);
  std::vector<int> state(count, 0);  // 0 unvisited, 1 in progress, 2 done (cycles stop at 1).
  std::function<const Eigen::Matrix4d&(int)> get = [&](int i) -> const Eigen::Matrix4d& {
    if (state[i] == 2) return world[i];
    state[i] = 1;
    const Eigen::Matrix4d local = LocalMatrix(m.nodes[i]);
    world[i] =
        parent[i] >= 0 && state[parent[i]] != 1 ? Eigen::Matrix4d(get(parent[i]) * local) : local;
    state[i] = 2;
    return world[i];
  };
  for (int i = 0; i < count; ++i) get(i);
  return world;
}

float SrgbToLinear(float c) {
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

Status ReadIndices(const tinygltf::Model& m, const tinygltf::Primitive& p, std::size_t vertex_count,
                   std::vector<std::uint32_t>* out) {
  out->clear();
  if (p.indices < 0) {
    for (std::size_t i = 0; i < vertex_count; ++i) out->push_back(static_cast<std::uint32_t>(i));
    return Status::Ok();
  }
  const tinygltf::Accessor& a = m.accessors[p.indices];
  const tinygltf::BufferView& v = m.bufferViews[a.bufferView];
  const tinygltf::Buffer& b = m.buffers[v.buffer];
  const int size = tinygltf::GetComponentSizeInBytes(a.componentType);
  if (size != 1 && size != 2 && size != 4) return Status::Error("unsupported index type");
  const std::size_t stride = v.byteStride ? v.byteStride : size;
  const std::size_t start = v.byteOffset + a.byteOffset;
  if (a.count > 0 && start + stride * (a.count - 1) + size > b.data.size()) {
    return Status::Error("index accessor runs past its buffer");
  }
  for (std::size_t i = 0; i < a.count; ++i) {
    const unsigned char* q = &b.data[start + stride * i];
    std::uint32_t idx =
        size == 1   ? q[0]
        : size == 2 ? static_cast<std::uint32_t>(q[0] | (q[1] << 8))
                    : static_cast<std::uint32_t>(q[0] | (q[1] << 8) | (q[2] << 16) | (q[3] << 24));
    if (idx >= vertex_count) return Status::Error("index " + std::to_string(idx) + " out of range");
    out->push_back(idx);
  }
  return Status::Ok();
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
    std::map<std::string, int> target;
    target["POSITION"] = b.AddFloats(Floats(model.expressions[c]), n, 3, TINYGLTF_TYPE_VEC3, true,
                                     TINYGLTF_TARGET_ARRAY_BUFFER);
    target["NORMAL"] = b.AddFloats(Floats(normal_delta), n, 3, TINYGLTF_TYPE_VEC3, false,
                                   TINYGLTF_TARGET_ARRAY_BUFFER);
    prim.targets.push_back(target);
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

  tinygltf::Node head;
  head.name = "head";
  head.mesh = 0;
  gltf.nodes.push_back(head);
  tinygltf::Scene scene;
  scene.name = options.name;
  scene.nodes = {0};
  gltf.scenes.push_back(scene);
  gltf.defaultScene = 0;

  tinygltf::TinyGLTF writer;
  std::ostringstream out;
  if (!writer.WriteGltfSceneToStream(&gltf, out, false, true))
    return Status::Error("tinygltf could not serialise the avatar");
  return out.str();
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
  tinygltf::TinyGLTF loader;
  tinygltf::Model m;
  std::string err, warn;
  bool ok = ext == ".glb" ? loader.LoadBinaryFromFile(&m, &err, &warn, path.string())
                          : loader.LoadASCIIFromFile(&m, &err, &warn, path.string());
  if (!ok) return Status::Error(path.string() + ": not a readable glTF: " + err);
  const std::vector<Eigen::Matrix4d> world_of = WorldMatrices(m);
  // Mesh nodes of the default scene (or of every root when there is none): (node, mesh).
  std::vector<std::pair<int, int>> instances;
  std::function<void(int, int)> visit = [&](int node, int depth) {
    if (node < 0 || node >= static_cast<int>(m.nodes.size()) || depth > 64) return;
    const tinygltf::Node& n = m.nodes[node];
    if (n.mesh >= 0 && n.mesh < static_cast<int>(m.meshes.size()))
      instances.emplace_back(node, n.mesh);
    for (int child : n.children) visit(child, depth + 1);
  };
  const int scene = m.defaultScene >= 0 ? m.defaultScene : 0;
  if (scene < static_cast<int>(m.scenes.size())) {
    for (int root : m.scenes[scene].nodes) visit(root, 0);
  }
  if (instances.empty()) {
    for (int i = 0; i < static_cast<int>(m.meshes.size()); ++i) instances.emplace_back(-1, i);
  }
  // The primitive whose targets map to the most channels (the face, not the eyes or the teeth).
  int best_instance = -1, best_primitive = -1, best_count = 0;
  std::vector<std::string> best_names;
  for (int k = 0; k < static_cast<int>(instances.size()); ++k) {
    const tinygltf::Mesh& mesh = m.meshes[instances[k].second];
    std::vector<std::string> names;
    if (mesh.extras.Has("targetNames") && mesh.extras.Get("targetNames").IsArray()) {
      const tinygltf::Value& arr = mesh.extras.Get("targetNames");
      for (std::size_t i = 0; i < arr.ArrayLen(); ++i)
        names.push_back(arr.Get(static_cast<int>(i)).Get<std::string>());
    }
    for (int p = 0; p < static_cast<int>(mesh.primitives.size()); ++p) {
      const tinygltf::Primitive& prim = mesh.primitives[p];
      if (prim.targets.empty() || !prim.attributes.count("POSITION")) continue;
      if (names.size() != prim.targets.size()) {
        return Status::Error(path.string() + ": mesh '" + mesh.name + "' has " +
                             std::to_string(prim.targets.size()) + " morph targets but " +
                             std::to_string(names.size()) + " extras.targetNames");
      }
      int count = 0;
      for (const std::string& name : names) count += FindChannel(name).has_value();
      if (count > best_count)
        best_count = count, best_instance = k, best_primitive = p, best_names = names;
    }
  }
  if (best_instance < 0)
    return Status::Error(path.string() + ": no mesh primitive with ARKit-named morph targets");
  const int node = instances[best_instance].first;
  const tinygltf::Mesh& mesh = m.meshes[instances[best_instance].second];
  const tinygltf::Primitive& prim = mesh.primitives[best_primitive];
  const std::vector<std::string>& names = best_names;
  const std::string where = path.string() + ": mesh '" + mesh.name + "'";
  GltfHead head;
  FaceModel& out = head.model;
  FACECAST_RETURN_IF_ERROR(ReadAccessor<3>(m, prim.attributes.at("POSITION"),
                                           &out.neutral.positions, where + " POSITION"));
  const std::size_t n = out.neutral.positions.size();
  // Per-vertex transform into the scene's frame. A skinned mesh ignores its node's transform (glTF
  // 2.0, 3.7.3): its vertices are placed by their joints, sum_k w_k * world(joint_k) * IBM_k, here
  // in the pose the file stores (the bind pose of an unanimated rig).
  std::vector<Eigen::Matrix4f> vertex_world;
  Eigen::Matrix4d rigid = node >= 0 ? world_of[node] : Eigen::Matrix4d::Identity();
  const int skin = node >= 0 ? m.nodes[node].skin : -1;
  if (skin >= 0 && skin < static_cast<int>(m.skins.size()) && prim.attributes.count("JOINTS_0") &&
      prim.attributes.count("WEIGHTS_0")) {
    const tinygltf::Skin& s = m.skins[skin];
    std::vector<Eigen::Matrix4d> joint(s.joints.size(), Eigen::Matrix4d::Identity());
    std::vector<Eigen::Matrix4d> ibm(s.joints.size(), Eigen::Matrix4d::Identity());
    if (s.inverseBindMatrices >= 0) {
      const tinygltf::Accessor& a = m.accessors[s.inverseBindMatrices];
      if (a.type != TINYGLTF_TYPE_MAT4 || a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT ||
          a.count < s.joints.size() || a.bufferView < 0)
        return Status::Error(where + ": skin inverseBindMatrices: expected float MAT4 per joint");
      const tinygltf::BufferView& v = m.bufferViews[a.bufferView];
      const tinygltf::Buffer& b = m.buffers[v.buffer];
      const std::size_t stride = v.byteStride ? v.byteStride : 64;
      const std::size_t start = v.byteOffset + a.byteOffset;
      if (start + stride * (s.joints.size() - 1) + 64 > b.data.size())
        return Status::Error(where + ": skin inverseBindMatrices run past their buffer");
      for (std::size_t j = 0; j < s.joints.size(); ++j) {
        float f[16];
        std::memcpy(f, &b.data[start + stride * j], 64);
        for (int i = 0; i < 16; ++i) ibm[j].data()[i] = f[i];
      }
    }
    for (std::size_t j = 0; j < s.joints.size(); ++j) {
      if (s.joints[j] < 0 || s.joints[j] >= static_cast<int>(m.nodes.size()))
        return Status::Error(where + ": skin joint " + std::to_string(j) + " is not a node");
      joint[j] = world_of[s.joints[j]] * ibm[j];
    }
    std::vector<Eigen::Vector4f> joints, weights;
    FACECAST_RETURN_IF_ERROR(
        ReadVec4(m, prim.attributes.at("JOINTS_0"), false, &joints, where + " JOINTS_0"));
    FACECAST_RETURN_IF_ERROR(
        ReadVec4(m, prim.attributes.at("WEIGHTS_0"), true, &weights, where + " WEIGHTS_0"));
    if (joints.size() != n || weights.size() != n)
      return Status::Error(where + ": JOINTS_0/WEIGHTS_0 have the wrong count");
    vertex_world.resize(n);
    for (std::size_t v = 0; v < n; ++v) {
      Eigen::Matrix4d sum = Eigen::Matrix4d::Zero();
      double total = 0.0;
      for (int c = 0; c < 4; ++c) {
        const int j = static_cast<int>(joints[v][c]);
        if (weights[v][c] <= 0.0f) continue;
        if (j < 0 || j >= static_cast<int>(joint.size()))
          return Status::Error(where + ": JOINTS_0 of vertex " + std::to_string(v) +
                               " names joint " + std::to_string(j) + " outside the skin");
        sum += weights[v][c] * joint[j];
        total += weights[v][c];
      }
      vertex_world[v] = (total > 0.0 ? Eigen::Matrix4d(sum / total) : rigid).cast<float>();
    }
    head.skinned = true;
    FACECAST_LOG_INFO("%s: skinned head, read through the skin's %zu joints", path.string().c_str(),
                      s.joints.size());
  } else {
    vertex_world.assign(n, rigid.cast<float>());
  }
  for (std::size_t v = 0; v < n; ++v)
    out.neutral.positions[v] = (vertex_world[v] * out.neutral.positions[v].homogeneous()).head<3>();
  FACECAST_RETURN_IF_ERROR(ReadIndices(m, prim, n, &out.neutral.indices));
  if (prim.attributes.count("TEXCOORD_0")) {
    FACECAST_RETURN_IF_ERROR(ReadAccessor<2>(m, prim.attributes.at("TEXCOORD_0"), &out.neutral.uvs,
                                             where + " TEXCOORD_0"));
    if (out.neutral.uvs.size() != n)
      return Status::Error(where + ": TEXCOORD_0 has the wrong count");
  } else {
    out.neutral.uvs.assign(n, Eigen::Vector2f::Zero());
  }
  // A mirroring transform flips the winding; keep triangles counter-clockwise seen from outside.
  if (vertex_world.front().topLeftCorner<3, 3>().determinant() < 0.0f) {
    for (std::size_t k = 0; k + 2 < out.neutral.indices.size(); k += 3)
      std::swap(out.neutral.indices[k + 1], out.neutral.indices[k + 2]);
  }
  ComputeNormals(out.neutral.positions, out.neutral.indices, &out.neutral.normals);
  // Albedo: the material's base colour factor (linear) times COLOR_0; the texture comes separately.
  Eigen::Vector3f base(0.8f, 0.6f, 0.5f);
  if (prim.material >= 0 && prim.material < static_cast<int>(m.materials.size())) {
    const auto& pbr = m.materials[prim.material].pbrMetallicRoughness;
    if (pbr.baseColorFactor.size() >= 3)
      base = Eigen::Vector3f(static_cast<float>(pbr.baseColorFactor[0]),
                             static_cast<float>(pbr.baseColorFactor[1]),
                             static_cast<float>(pbr.baseColorFactor[2]));
    const int tex = pbr.baseColorTexture.index;
    if (tex >= 0 && tex < static_cast<int>(m.textures.size())) {
      const int source = m.textures[tex].source;
      if (source >= 0 && source < static_cast<int>(m.images.size())) {
        const tinygltf::Image& im = m.images[source];
        if (im.width > 0 && im.height > 0 && im.bits == 8 && im.component >= 3 &&
            im.image.size() >= static_cast<std::size_t>(im.width) * im.height * im.component) {
          head.texture.create(im.height, im.width, CV_32FC3);
          for (int y = 0; y < im.height; ++y) {
            for (int x = 0; x < im.width; ++x) {
              const unsigned char* px =
                  &im.image[(static_cast<std::size_t>(y) * im.width + x) * im.component];
              head.texture.at<cv::Vec3f>(y, x) =
                  cv::Vec3f(SrgbToLinear(px[0] / 255.0f), SrgbToLinear(px[1] / 255.0f),
                            SrgbToLinear(px[2] / 255.0f));
            }
          }
        } else {
          FACECAST_LOG_INFO("%s: base colour texture '%s' not decoded (%d-bit, %d components)",
                            path.string().c_str(), im.name.c_str(), im.bits, im.component);
        }
      }
    }
  }
  // A material with no colour at all (white factor, no texture, no COLOR_0: facecap_plain) would
  // render a white head; as a test subject it gets the default skin tone instead.
  if (head.texture.empty() && !prim.attributes.count("COLOR_0") &&
      base.isApprox(Eigen::Vector3f::Ones()))
    base = Eigen::Vector3f(0.8f, 0.6f, 0.5f);
  out.neutral.colors.assign(n, base.cwiseMax(0.0f).cwiseMin(1.0f));
  if (prim.attributes.count("COLOR_0")) {
    std::vector<Eigen::Vector3f> tint;
    const tinygltf::Accessor& a = m.accessors[prim.attributes.at("COLOR_0")];
    if (a.type == TINYGLTF_TYPE_VEC3 && a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT &&
        ReadAccessor<3>(m, prim.attributes.at("COLOR_0"), &tint, where + " COLOR_0").ok() &&
        tint.size() == n) {
      for (std::size_t v = 0; v < n; ++v)
        out.neutral.colors[v] = out.neutral.colors[v].cwiseProduct(tint[v]);
    }
  }
  out.parts.assign(n, VertexPart::kSkin);
  for (auto& e : out.expressions) e.assign(n, Eigen::Vector3f::Zero());
  int used = 0;
  for (std::size_t t = 0; t < prim.targets.size(); ++t) {
    std::optional<int> channel = FindChannel(names[t]);
    if (!channel || !prim.targets[t].count("POSITION")) continue;
    FACECAST_RETURN_IF_ERROR(ReadAccessor<3>(m, prim.targets[t].at("POSITION"),
                                             &out.expressions[*channel],
                                             where + " target '" + names[t] + "'"));
    if (out.expressions[*channel].size() != n)
      return Status::Error(where + ": target '" + names[t] + "' has the wrong count");
    for (std::size_t v = 0; v < n; ++v)
      out.expressions[*channel][v] =
          vertex_world[v].topLeftCorner<3, 3>() * out.expressions[*channel][v];
    out.has_expression[*channel] = true;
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
                    prim.targets.size());
  FACECAST_RETURN_IF_ERROR(ValidateFaceModel(out));
  return head;
}

}  // namespace facecast::capture::face
