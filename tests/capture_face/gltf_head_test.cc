// glTF heads as render --avatar and track --face read them: a skinned head is placed by its skin
// (joint world matrices x inverse bind matrices, blended by WEIGHTS_0), not by its node, and a
// base colour texture is decoded (sRGB -> linear) and baked into the vertex colours. The truth is
// the model the test wraps into the file; its lip landmarks are defined on what was read.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/capture/face/head_frame.h"
#include "facecast/capture/face/lip_landmarks.h"
#include "facecast/shared/files.h"

namespace facecast::capture::face {
namespace {

namespace fs = std::filesystem;

int AddBytes(tinygltf::Model* g, const void* data, std::size_t bytes) {
  auto& buf = g->buffers[0].data;
  tinygltf::BufferView v;
  v.buffer = 0;
  v.byteOffset = buf.size();
  v.byteLength = bytes;
  const auto* p = static_cast<const unsigned char*>(data);
  buf.insert(buf.end(), p, p + bytes);
  while (buf.size() % 4) buf.push_back(0);
  g->bufferViews.push_back(v);
  return static_cast<int>(g->bufferViews.size() - 1);
}

int AddAccessor(tinygltf::Model* g, const void* data, std::size_t count, int type, int component,
                std::size_t element_bytes) {
  tinygltf::Accessor a;
  a.bufferView = AddBytes(g, data, count * element_bytes);
  a.componentType = component;
  a.count = count;
  a.type = type;
  g->accessors.push_back(a);
  return static_cast<int>(g->accessors.size() - 1);
}

// The generated face stored in centimetres under an armature (scale 0.01, turned 90 degrees), on a
// mesh node whose own transform (scale 0.3) a skinned mesh must ignore; two joints, each of whose
// world x inverse bind matrix maps the stored centimetres back to the original metres.
std::string SkinnedTexturedGlb(const FaceModel& face, const cv::Mat& texture_bgr) {
  tinygltf::Model g;
  g.asset.version = "2.0";
  g.buffers.resize(1);
  const std::size_t n = face.neutral.positions.size();
  std::vector<Eigen::Vector3f> cm(n);
  for (std::size_t v = 0; v < n; ++v) cm[v] = 100.0f * face.neutral.positions[v];
  tinygltf::Primitive prim;
  prim.attributes["POSITION"] =
      AddAccessor(&g, cm.data(), n, TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT, 12);
  g.accessors.back().minValues = {-100, -100, -100};
  g.accessors.back().maxValues = {100, 100, 100};
  prim.attributes["TEXCOORD_0"] = AddAccessor(&g, face.neutral.uvs.data(), n, TINYGLTF_TYPE_VEC2,
                                              TINYGLTF_COMPONENT_TYPE_FLOAT, 8);
  std::vector<std::uint16_t> joints(4 * n, 0);
  std::vector<float> weights(4 * n, 0.0f);
  for (std::size_t v = 0; v < n; ++v) {
    joints[4 * v + 1] = 1;
    weights[4 * v] = 0.25f + 0.5f * (v % 2);
    weights[4 * v + 1] = 1.0f - weights[4 * v];
  }
  prim.attributes["JOINTS_0"] = AddAccessor(&g, joints.data(), n, TINYGLTF_TYPE_VEC4,
                                            TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, 8);
  prim.attributes["WEIGHTS_0"] =
      AddAccessor(&g, weights.data(), n, TINYGLTF_TYPE_VEC4, TINYGLTF_COMPONENT_TYPE_FLOAT, 16);
  prim.indices = AddAccessor(&g, face.neutral.indices.data(), face.neutral.indices.size(),
                             TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, 4);
  tinygltf::Value::Array names;
  std::vector<std::vector<Eigen::Vector3f>> deltas;
  for (int c = 0; c < kChannelCount; ++c) {
    if (!face.has_expression[c]) continue;
    std::vector<Eigen::Vector3f> d(n);
    for (std::size_t v = 0; v < n; ++v) d[v] = 100.0f * face.expressions[c][v];
    std::map<std::string, int> target;
    target["POSITION"] =
        AddAccessor(&g, d.data(), n, TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT, 12);
    prim.targets.push_back(target);
    names.emplace_back(std::string(kChannels[c].name));
  }
  prim.material = 0;
  tinygltf::Mesh mesh;
  mesh.name = "Wolf3D_Head";
  mesh.primitives.push_back(prim);
  tinygltf::Value::Object extras;
  extras["targetNames"] = tinygltf::Value(names);
  mesh.extras = tinygltf::Value(extras);
  g.meshes.push_back(mesh);

  std::vector<unsigned char> png;
  cv::imencode(".png", texture_bgr, png);
  tinygltf::Image image;
  image.mimeType = "image/png";
  image.bufferView = AddBytes(&g, png.data(), png.size());
  g.images.push_back(image);
  tinygltf::Texture tex;
  tex.source = 0;
  g.textures.push_back(tex);
  tinygltf::Material mat;
  mat.pbrMetallicRoughness.baseColorTexture.index = 0;
  mat.pbrMetallicRoughness.baseColorFactor = {0.5, 1.0, 1.0, 1.0};
  g.materials.push_back(mat);

  // Armature (0) -> joints (1, 2); the skinned mesh node (3) sits at the root with a bogus scale.
  tinygltf::Node armature, neck, head, body;
  armature.name = "Armature";
  armature.scale = {0.01, 0.01, 0.01};
  armature.rotation = {0.7071067811865476, 0.0, 0.0, 0.7071067811865476};
  armature.children = {1, 2};
  neck.name = "Neck";
  neck.translation = {0.0, 0.0, 140.0};
  head.name = "Head";
  head.translation = {3.0, -2.0, 160.0};
  head.rotation = {0.0, 0.0, 0.2588190451, 0.9659258263};
  body.name = "Body";
  body.mesh = 0;
  body.skin = 0;
  body.scale = {0.3, 0.3, 0.3};
  g.nodes = {armature, neck, head, body};
  // IBM_j = world(joint_j)^-1 * (stored cm -> metres).
  auto world = [&](const tinygltf::Node& j) {
    Eigen::Affine3d a = Eigen::Affine3d::Identity();
    a.rotate(Eigen::Quaterniond(armature.rotation[3], armature.rotation[0], armature.rotation[1],
                                armature.rotation[2]));
    a.scale(0.01);
    Eigen::Affine3d l = Eigen::Affine3d::Identity();
    l.translate(Eigen::Vector3d(j.translation[0], j.translation[1], j.translation[2]));
    if (j.rotation.size() == 4)
      l.rotate(Eigen::Quaterniond(j.rotation[3], j.rotation[0], j.rotation[1], j.rotation[2]));
    return Eigen::Matrix4d((a * l).matrix());
  };
  Eigen::Matrix4d to_metres = Eigen::Matrix4d::Identity();
  to_metres.topLeftCorner<3, 3>() *= 0.01;
  std::vector<float> ibm(32);
  for (int j = 0; j < 2; ++j) {
    const Eigen::Matrix4f m = (world(j == 0 ? neck : head).inverse() * to_metres).cast<float>();
    std::memcpy(&ibm[16 * static_cast<std::size_t>(j)], m.data(), 64);
  }
  tinygltf::Skin skin;
  skin.joints = {1, 2};
  skin.inverseBindMatrices =
      AddAccessor(&g, ibm.data(), 2, TINYGLTF_TYPE_MAT4, TINYGLTF_COMPONENT_TYPE_FLOAT, 64);
  g.skins.push_back(skin);
  tinygltf::Scene scene;
  scene.nodes = {0, 3};
  g.scenes.push_back(scene);
  g.defaultScene = 0;
  tinygltf::TinyGLTF writer;
  std::ostringstream out;
  EXPECT_TRUE(writer.WriteGltfSceneToStream(&g, out, false, true));
  return out.str();
}

TEST(GltfHead, ASkinnedHeadIsReadThroughItsSkinAndItsTextureIsDecoded) {
  const FaceModel face = GenerateFaceModel();
  cv::Mat texture(2, 2, CV_8UC3);
  texture.at<cv::Vec3b>(0, 0) = {0, 0, 255};  // BGR: red at the top left...
  texture.at<cv::Vec3b>(0, 1) = {0, 255, 0};
  texture.at<cv::Vec3b>(1, 0) = {255, 0, 0};
  texture.at<cv::Vec3b>(1, 1) = {128, 128, 128};
  const fs::path path = fs::temp_directory_path() / "facecast_gltf_head_test_skinned.glb";
  ASSERT_TRUE(WriteFileAtomically(path, SkinnedTexturedGlb(face, texture)).ok());
  Result<GltfHead> head = LoadGltfHead(path);
  ASSERT_TRUE(head.ok()) << head.message();
  EXPECT_TRUE(head->skinned);
  EXPECT_FLOAT_EQ(head->scale, 1.0f) << "read through the skin, the head is already in metres";
  const FaceModel& m = head->model;
  ASSERT_EQ(m.neutral.vertex_count(), face.neutral.vertex_count());
  float worst = 0.0f, worst_delta = 0.0f;
  for (int v = 0; v < m.neutral.vertex_count(); ++v)
    worst = std::max(worst, (m.neutral.positions[v] - face.neutral.positions[v]).norm());
  const int jaw = *ChannelIndex("jawOpen");
  ASSERT_TRUE(m.has_expression[jaw]);
  for (int v = 0; v < m.neutral.vertex_count(); ++v)
    worst_delta = std::max(worst_delta, (m.expressions[jaw][v] - face.expressions[jaw][v]).norm());
  EXPECT_LT(worst, 2e-6f) << "metres";
  EXPECT_LT(worst_delta, 2e-6f);
  // Texture: 2x2, linear; the top-left texel is pure red (sRGB 255 -> 1), grey 128 -> 0.216.
  ASSERT_EQ(head->texture.rows, 2);
  ASSERT_EQ(head->texture.cols, 2);
  EXPECT_NEAR(head->texture.at<cv::Vec3f>(0, 0)[0], 1.0f, 1e-6f);
  EXPECT_NEAR(head->texture.at<cv::Vec3f>(0, 0)[1], 0.0f, 1e-6f);
  EXPECT_NEAR(head->texture.at<cv::Vec3f>(1, 1)[0], 0.2158605f, 1e-4f);
  // The model's own colour is the base colour factor; LoadFaceModelAny bakes the texel in.
  EXPECT_NEAR(m.neutral.colors[0].x(), 0.5f, 1e-6f);
  Result<FaceModel> baked = LoadFaceModelAny(path);
  ASSERT_TRUE(baked.ok()) << baked.message();
  for (int v = 0; v < m.neutral.vertex_count(); v += 97) {
    const Eigen::Vector2f uv = m.neutral.uvs[v];
    const int tx = std::min(1, static_cast<int>((uv.x() - std::floor(uv.x())) * 2));
    const int ty = std::min(1, static_cast<int>((uv.y() - std::floor(uv.y())) * 2));
    const cv::Vec3f t = head->texture.at<cv::Vec3f>(ty, tx);
    EXPECT_NEAR(baked->neutral.colors[v].x(), 0.5f * t[0], 1e-6f) << "vertex " << v;
    EXPECT_NEAR(baked->neutral.colors[v].y(), 1.0f * t[1], 1e-6f) << "vertex " << v;
  }
  // Its lip landmarks are defined on what was read (lip_landmarks.h): the slit's ends and rows
  // are the generator's own corner and lip-line vertices, whatever the texture's colours do
  // (here four flat quadrants meeting on the face's midline).
  Result<LipLandmarks> lips = FindLipLandmarks(m, head->texture);
  ASSERT_TRUE(lips.ok()) << lips.message();
  for (int l : {0, 1, 12, 13, 14, 15, 16, 17})
    EXPECT_EQ(lips->vertices[l], face.landmarks[l]) << "landmark " << l;
  // So is its head frame's origin (head_frame.h): read with no landmarks and no vertex parts, the
  // mouth's corners are still the generator's, as on the generated model itself.
  const HeadFrame frame = FindHeadFrame(m);
  EXPECT_EQ(frame.origin, HeadOrigin::kMouthCorners);
  const Eigen::Vector3f corners = 0.5f * (face.neutral.positions[face.landmarks[0]] +
                                          face.neutral.positions[face.landmarks[1]]);
  EXPECT_LT((frame.model_from_head.translation() - corners).norm(), 2e-6f);
  EXPECT_LT((frame.model_from_head.translation() - MouthCentre(face)).norm(), 2e-6f);
  fs::remove(path);
}

}  // namespace
}  // namespace facecast::capture::face
