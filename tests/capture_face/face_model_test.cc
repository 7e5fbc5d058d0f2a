// The generated face model: determinism (against the committed assets), topology, per-channel
// regions, left/right mirror symmetry, the binary and glTF forms, and the ARKit glTF loader.
#include "facecast/capture/face/face_model.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <string>

#include "facecast/capture/face/face_generator.h"
#include "facecast/capture/face/gltf_avatar.h"
#include "facecast/shared/files.h"

namespace facecast::capture::face {
namespace {

const FaceModel& Model() {
  static const FaceModel model = GenerateFaceModel();
  return model;
}

std::filesystem::path TempPath(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         ("facecast_face_test_" + std::to_string(::getpid()) + "_" + name);
}

float MaxDelta(const std::vector<Eigen::Vector3f>& d) {
  float m = 0.0f;
  for (const auto& v : d) m = std::max(m, v.norm());
  return m;
}

TEST(FaceGenerator, IsDeterministic) {
  const FaceModel again = GenerateFaceModel();
  ASSERT_EQ(again.neutral.positions.size(), Model().neutral.positions.size());
  Result<std::string> a = EncodeGlbAvatar(MakeAvatar(Model(), 1), {});
  Result<std::string> b = EncodeGlbAvatar(MakeAvatar(again, 1), {});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
}

TEST(FaceGenerator, CommittedAvatarsMatchTheGenerator) {
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  if (source == nullptr) GTEST_SKIP() << "FACECAST_SOURCE_DIR not set";
  for (auto [name, identity] : {std::pair<const char*, int>{"a", 1}, {"b", 2}}) {
    const std::filesystem::path path = std::filesystem::path(source) / "assets/face" /
                                       (std::string("facecast_face_") + name + ".glb");
    Result<FaceModel> loaded = LoadFaceModelAny(path);
    ASSERT_TRUE(loaded.ok()) << loaded.message();
    const FaceModel expected = MakeAvatar(Model(), identity);
    ASSERT_EQ(loaded->neutral.positions.size(), expected.neutral.positions.size()) << path;
    float worst = 0.0f;
    for (std::size_t v = 0; v < expected.neutral.positions.size(); ++v) {
      worst =
          std::max(worst, (loaded->neutral.positions[v] - expected.neutral.positions[v]).norm());
      for (int c = 0; c < kChannelCount; ++c) {
        worst = std::max(worst, (loaded->expressions[c][v] - expected.expressions[c][v]).norm());
      }
    }
    // Bit-identical on the machine that generated them; 1 micron allows another libm.
    EXPECT_LT(worst, 1e-6f) << path << " is stale: regenerate with assets/face/regenerate.sh";
    // The whole file, parts and rig included, byte for byte as make-face writes it (the exact
    // check holds on the generating platform; the one above says how far another libm moved).
    Result<std::string> committed = ReadFile(path);
    Result<std::string> made =
        EncodeProjectAvatar(Model(), name, static_cast<std::uint64_t>(identity));
    ASSERT_TRUE(committed.ok() && made.ok());
    EXPECT_TRUE(*committed == *made)
        << path << " differs from make-face's output (" << committed->size() << " vs "
        << made->size() << " bytes): regenerate with assets/face/regenerate.sh";
  }
  Result<FaceModel> binary =
      LoadFaceModel(std::filesystem::path(source) / "assets/face/facecast_face.fcface");
  ASSERT_TRUE(binary.ok()) << binary.message();
  ASSERT_EQ(binary->neutral.positions.size(), Model().neutral.positions.size());
  for (std::size_t v = 0; v < Model().neutral.positions.size(); ++v) {
    ASSERT_LT((binary->neutral.positions[v] - Model().neutral.positions[v]).norm(), 1e-6f);
  }
}

TEST(FaceGenerator, MeshIsClosedAndConsistentlyOriented) {
  const FaceMesh& mesh = Model().neutral;
  EXPECT_GT(mesh.vertex_count(), 3000);
  EXPECT_LT(mesh.vertex_count(), 12000);
  std::set<std::pair<std::uint32_t, std::uint32_t>> directed;
  for (std::size_t k = 0; k < mesh.indices.size(); k += 3) {
    for (int e = 0; e < 3; ++e) {
      auto edge = std::make_pair(mesh.indices[k + e], mesh.indices[k + (e + 1) % 3]);
      EXPECT_TRUE(directed.insert(edge).second)
          << "edge used twice in one direction: orientation flips";
    }
  }
  for (const auto& [a, b] : directed)
    EXPECT_TRUE(directed.count({b, a})) << "open edge " << a << "-" << b;
  // Outward normals: the front of the face looks along +Z.
  int front = 0, outward = 0;
  for (int v = 0; v < mesh.vertex_count(); ++v) {
    if (Model().parts[v] == VertexPart::kMouthInterior || mesh.positions[v].z() < 0.07f) continue;
    ++front;
    outward += mesh.normals[v].z() > 0.0f;
  }
  EXPECT_GT(front, 200);
  EXPECT_GT(outward, front * 98 / 100);
}

TEST(FaceGenerator, EveryChannelMovesOnlyItsRegion) {
  const FaceModel& m = Model();
  const MouthGeometry mouth = GeneratedMouth();
  for (int c = 0; c < kChannelCount; ++c) {
    SCOPED_TRACE(std::string(kChannels[c].name));
    const std::string_view name = kChannels[c].name;
    const auto& d = m.expressions[c];
    EXPECT_TRUE(m.has_expression[c]);
    EXPECT_GT(MaxDelta(d), 0.002f) << "moves less than 2 mm";
    EXPECT_LT(MaxDelta(d), 0.05f) << "moves more than 5 cm";
    // mouthLeft/mouthRight shift the whole mouth sideways; the other ...Left/...Right act on one
    // half.
    const bool shift = name == "mouthLeft" || name == "mouthRight";
    const bool left = name.ends_with("Left") && !shift, right = name.ends_with("Right") && !shift;
    for (int v = 0; v < m.neutral.vertex_count(); ++v) {
      if (d[v].norm() == 0.0f) continue;
      const Eigen::Vector3f& p = m.neutral.positions[v];
      const bool lips = std::abs(p.x()) < mouth.corner_x &&
                        std::abs(p.y() - mouth.line_y) < 0.010f;  // The lip red and a margin.
      ASSERT_GT(p.z(), -0.04f) << "vertex " << v << " at the back of the head moves";
      if (shift) {
        ASSERT_GT(d[v].x() * (name == "mouthLeft" ? 1.0f : -1.0f), 0.0f)
            << "the mouth shifts the wrong way";
      }
      if (left) {
        ASSERT_GT(p.x(), -0.0025f) << "a left channel moves the right half";
      }
      if (right) {
        ASSERT_LT(p.x(), 0.0025f) << "a right channel moves the left half";
      }
      if (kChannels[c].region == Region::kUpperFace) {
        ASSERT_FALSE(lips || m.parts[v] == VertexPart::kMouthInterior)
            << "an upper-face channel moves the lips at " << p.transpose() << " by " << d[v].norm();
        if (name.starts_with("brow")) {
          ASSERT_GT(p.y(), mouth.line_y + 0.03f) << "a brow channel moves below the eyes";
        }
        if (name.starts_with("cheekSquint")) {
          ASSERT_GT(p.y(), mouth.line_y + 0.01f) << "a cheek squint moves the lips";
        }
      } else {
        ASSERT_LT(p.y(), mouth.line_y + 0.05f) << "a lower-face channel moves above the nose";
        ASSERT_LT(std::abs(p.x()), 0.075f);
      }
    }
  }
}

TEST(FaceGenerator, LeftAndRightChannelsMirrorEachOther) {
  const FaceModel& m = Model();
  const int n = m.neutral.vertex_count();
  // Mirror vertex of each vertex: same part, position (-x, y, z).
  std::vector<int> mirror(n, -1);
  for (int v = 0; v < n; ++v) {
    const Eigen::Vector3f q(-m.neutral.positions[v].x(), m.neutral.positions[v].y(),
                            m.neutral.positions[v].z());
    float best = 1e9f;
    for (int w = 0; w < n; ++w) {
      if (m.parts[w] != m.parts[v]) continue;
      const float dist = (m.neutral.positions[w] - q).squaredNorm();
      if (dist < best) {
        best = dist;
        mirror[v] = w;
      }
    }
    ASSERT_LT(std::sqrt(best), 1e-5f) << "mesh not symmetric at vertex " << v;
  }
  for (int c = 0; c < kChannelCount; ++c) {
    const std::string_view name = kChannels[c].name;
    if (!name.ends_with("Left")) continue;
    const std::string right = std::string(name.substr(0, name.size() - 4)) + "Right";
    const int r = *ChannelIndex(right);
    SCOPED_TRACE(right);
    for (int v = 0; v < n; ++v) {
      Eigen::Vector3f flipped = m.expressions[r][mirror[v]];
      flipped.x() = -flipped.x();
      ASSERT_LT((m.expressions[c][v] - flipped).norm(), 1e-5f) << "vertex " << v;
    }
  }
}

TEST(FaceGenerator, IdentityComponentsAreOrthogonalAndOrdered) {
  const FaceModel& m = Model();
  ASSERT_EQ(static_cast<int>(m.identity.size()), kIdentityComponentCount);
  auto dot = [&](int a, int b) {
    double s = 0.0;
    for (int v = 0; v < m.neutral.vertex_count(); ++v)
      s += m.identity[a][v].cast<double>().dot(m.identity[b][v].cast<double>());
    return s;
  };
  for (int a = 0; a < kIdentityComponentCount; ++a) {
    EXPECT_GT(dot(a, a), 0.0);
    if (a > 0) {
      EXPECT_LE(dot(a, a), dot(a - 1, a - 1) * 1.0001);
    }
    for (int b = 0; b < a; ++b)
      EXPECT_LT(std::abs(dot(a, b)) / std::sqrt(dot(a, a) * dot(b, b)), 1e-4);
  }
  EXPECT_EQ(IdentityCoefficients(0), std::vector<double>(kIdentityComponentCount, 0.0));
  EXPECT_NE(IdentityCoefficients(1), IdentityCoefficients(2));
  EXPECT_EQ(IdentityCoefficients(7), IdentityCoefficients(7));
}

TEST(FaceModelBinary, RoundTripsExactly) {
  const auto path = TempPath("roundtrip.fcface");
  ASSERT_TRUE(SaveFaceModel(Model(), path).ok());
  Result<FaceModel> back = LoadFaceModel(path);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->neutral.positions, Model().neutral.positions);
  EXPECT_EQ(back->neutral.indices, Model().neutral.indices);
  EXPECT_EQ(back->landmarks, Model().landmarks);
  for (int c = 0; c < kChannelCount; ++c) EXPECT_EQ(back->expressions[c], Model().expressions[c]);
  EXPECT_EQ(back->identity, Model().identity);
  std::filesystem::remove(path);
}

// The headset rim (FaceModel::headset_rim_up_m): a model without one is written as version 1,
// as before (the committed assets are such files and still load); with one as version 2, which
// carries it; an implausible rim is refused with the field named.
TEST(FaceModelBinary, TheHeadsetRimIsVersionTwoAndVersionOneStillLoads) {
  Result<std::string> plain = EncodeFaceModel(Model());
  ASSERT_TRUE(plain.ok()) << plain.message();
  EXPECT_EQ(static_cast<unsigned char>((*plain)[8]), 1u) << "no rim: version 1";
  Result<FaceModel> v1 = DecodeFaceModel(*plain, "v1.fcface");
  ASSERT_TRUE(v1.ok()) << v1.message();
  EXPECT_TRUE(std::isnan(v1->headset_rim_up_m));
  EXPECT_EQ(v1->neutral.positions, Model().neutral.positions);

  FaceModel with = Model();
  with.headset_rim_up_m = 0.0437f;
  Result<std::string> v2 = EncodeFaceModel(with);
  ASSERT_TRUE(v2.ok()) << v2.message();
  EXPECT_EQ(static_cast<unsigned char>((*v2)[8]), 2u);
  EXPECT_EQ(v2->size(), plain->size() + 4);
  Result<FaceModel> back = DecodeFaceModel(*v2, "v2.fcface");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->headset_rim_up_m, 0.0437f);
  EXPECT_EQ(back->landmarks, Model().landmarks);

  with.headset_rim_up_m = -0.02f;
  Result<std::string> bad = EncodeFaceModel(with);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("headset rim"), std::string::npos) << bad.message();
}

TEST(FaceModelBinary, RejectsCorruptAndTruncatedFiles) {
  const auto path = TempPath("corrupt.fcface");
  ASSERT_TRUE(SaveFaceModel(Model(), path).ok());
  std::string bytes = *ReadFile(path);
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  ASSERT_TRUE(WriteFileAtomically(path, flipped).ok());
  Result<FaceModel> bad = LoadFaceModel(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find(path.string()), std::string::npos) << bad.message();
  ASSERT_TRUE(WriteFileAtomically(path, bytes.substr(0, bytes.size() - 1000)).ok());
  bad = LoadFaceModel(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("truncated"), std::string::npos) << bad.message();
  ASSERT_TRUE(WriteFileAtomically(path, "FCFACE\0\0garbage").ok());
  EXPECT_FALSE(LoadFaceModel(path).ok());
  ASSERT_TRUE(WriteFileAtomically(path, "hello").ok());
  EXPECT_FALSE(LoadFaceModel(path).ok());
  std::filesystem::remove(path);
}

TEST(GltfAvatar, HasHeadNodeTargetsNamedByChannelAndRoundTrips) {
  const auto path = TempPath("avatar.glb");
  GltfAvatarOptions options;
  options.skin = SkinTone(2);
  const FaceModel avatar = MakeAvatar(Model(), 2);
  ASSERT_TRUE(WriteGlbAvatar(avatar, options, path).ok());
  tinygltf::TinyGLTF loader;
  tinygltf::Model g;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&g, &err, &warn, path.string())) << err;
  ASSERT_EQ(g.scenes.size(), 1u);
  ASSERT_EQ(g.scenes[0].nodes.size(), 1u);
  EXPECT_EQ(g.nodes[g.scenes[0].nodes[0]].name, "head");
  ASSERT_EQ(g.meshes.size(), 1u);
  const tinygltf::Primitive& prim = g.meshes[0].primitives.at(0);
  ASSERT_EQ(static_cast<int>(prim.targets.size()), kChannelCount);
  const tinygltf::Value& names = g.meshes[0].extras.Get("targetNames");
  ASSERT_EQ(static_cast<int>(names.ArrayLen()), kChannelCount);
  for (int c = 0; c < kChannelCount; ++c) {
    EXPECT_EQ(names.Get(c).Get<std::string>(), kChannels[c].name);
    EXPECT_TRUE(prim.targets[c].count("POSITION") && prim.targets[c].count("NORMAL"));
  }
  for (const char* attribute : {"POSITION", "NORMAL", "TEXCOORD_0", "COLOR_0"})
    EXPECT_TRUE(prim.attributes.count(attribute)) << attribute;
  const auto& base = g.materials.at(0).pbrMetallicRoughness.baseColorFactor;
  EXPECT_NEAR(base[0], options.skin.x(), 1e-6);

  Result<FaceModel> back = LoadFaceModelAny(path);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->neutral.positions, avatar.neutral.positions);
  EXPECT_EQ(back->neutral.indices, avatar.neutral.indices);
  for (int c = 0; c < kChannelCount; ++c)
    EXPECT_EQ(back->expressions[c], avatar.expressions[c]) << kChannels[c].name;
  std::filesystem::remove(path);
}

TEST(GltfAvatar, LoadsArkitNamedFacecapModel) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  if (ref == nullptr ||
      !std::filesystem::exists(std::filesystem::path(ref) / "gltf/facecap/facecap_plain.glb")) {
    GTEST_SKIP() << "FACECAST_ASSETS_REF/gltf/facecap/facecap_plain.glb not available";
  }
  Result<FaceModel> m =
      LoadFaceModelAny(std::filesystem::path(ref) / "gltf/facecap/facecap_plain.glb");
  ASSERT_TRUE(m.ok()) << m.message();
  int present = 0;
  for (int c = 0; c < kChannelCount; ++c) present += m->has_expression[c];
  EXPECT_EQ(present, kChannelCount);
  // Through the node transforms and scaled to a human head in metres.
  float lo = 1e9f, hi = -1e9f;
  for (const auto& p : m->neutral.positions) lo = std::min(lo, p.x()), hi = std::max(hi, p.x());
  EXPECT_NEAR(hi - lo, kNominalHeadWidthM, 1e-4f);
  // ARKit's "Left" is the subject's left, which is +X for a model facing +Z, as in ours.
  for (const char* name : {"mouthSmileLeft", "browDownLeft", "mouthFrownLeft"}) {
    const int c = *ChannelIndex(name);
    double moment = 0.0;
    for (std::size_t v = 0; v < m->neutral.positions.size(); ++v)
      moment += m->expressions[c][v].norm() * m->neutral.positions[v].x();
    EXPECT_GT(moment, 0.0) << name;
  }
  // A corrupt glTF is an error that names the file.
  const auto path = TempPath("bad.glb");
  ASSERT_TRUE(WriteFileAtomically(path, "glTF\2\0\0\0junk").ok());
  Result<FaceModel> bad = LoadFaceModelAny(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find(path.string()), std::string::npos);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace facecast::capture::face
