// GPU-free parts of the viewer: glTF -> avatar model, retargeting, CSV playback, procedural eyes,
// layout and head pose, CPU morphing and skinning. No GL context anywhere in this binary.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>
#include <sstream>

#include "facecast/shared/channels.h"
#include "facecast/shared/csv.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/coeff_playback.h"
#include "facecast/viewer/label_text.h"
#include "facecast/viewer/participant_roster.h"
#include "facecast/viewer/procedural_eyes.h"
#include "facecast/viewer/retarget.h"
#include "facecast/viewer/scene_layout.h"
#include "test_gltf.h"

namespace facecast::viewer {
namespace {

using testing::FacePlane;
using testing::GltfBuilder;
using testing::WriteTemp;

// The source slot of an eye channel (after the 28 face channels).
std::size_t EyeSource(int eye_channel) {
  return static_cast<std::size_t>(kFirstEyeSource) + static_cast<std::size_t>(eye_channel);
}

std::filesystem::path AssetsRef() {
  const char* env = std::getenv("FACECAST_ASSETS_REF");
  return env ? std::filesystem::path(env) : std::filesystem::path();
}

#define SKIP_WITHOUT_ASSETS_REF()                                              \
  if (AssetsRef().empty() || !std::filesystem::exists(AssetsRef() / "gltf")) { \
    GTEST_SKIP() << "FACECAST_ASSETS_REF (../shared/assets-ref) is absent";    \
  }

AvatarAsset LoadPlane(bool glb = false, bool normals = true) {
  GltfBuilder b = FacePlane::Build(normals);
  const auto path = WriteTemp(glb ? "plane.glb" : "plane.gltf", glb ? b.ToGlb() : b.ToGltf());
  Result<AvatarAsset> asset = LoadAvatarAsset(path);
  EXPECT_TRUE(asset.ok()) << asset.message();
  return std::move(asset).value();
}

Status LoadError(const std::string& name, const std::string& bytes) {
  Result<AvatarAsset> asset = LoadAvatarAsset(WriteTemp(name, bytes));
  EXPECT_FALSE(asset.ok()) << name << " loaded but should not have";
  return asset.ok() ? Status::Ok() : asset.status();
}

// --- Asset
// -----------------------------------------------------------------------------------------

TEST(AvatarAsset, LoadsTheFacePlaneAsGltfAndGlbIdentically) {
  for (bool glb : {false, true}) {
    const AvatarAsset a = LoadPlane(glb);
    ASSERT_EQ(a.meshes.size(), 1u);
    const Mesh& mesh = a.meshes[0];
    EXPECT_EQ(mesh.name, "Face");
    EXPECT_EQ(mesh.target_names,
              (std::vector<std::string>{"jawOpen", "Face.eyeBlink_L", "MouthWide"}));
    EXPECT_EQ(mesh.default_weights, (std::vector<float>{0.0f, 0.0f, 0.5f}));
    EXPECT_EQ(a.target_count, 3);
    ASSERT_EQ(mesh.primitives.size(), 1u);
    const Primitive& p = mesh.primitives[0];
    EXPECT_EQ(p.positions, FacePlane::Positions());
    EXPECT_EQ(p.indices, FacePlane::Indices());
    ASSERT_EQ(p.position_deltas.size(), 3u);
    EXPECT_EQ(p.position_deltas[0], FacePlane::JawDelta());
    EXPECT_EQ(p.position_deltas[2], FacePlane::WideDelta());
    // Target 1 has no NORMAL: zeros.
    for (const glm::vec3& d : p.normal_deltas[1]) EXPECT_EQ(d, glm::vec3(0.0f));
    ASSERT_EQ(a.materials.size(), 1u);
    EXPECT_FLOAT_EQ(a.materials[0].base_color_factor.r, 0.9f);
    EXPECT_EQ(p.material, 0);
    // Hierarchy: head (root, +0.5 y) -> face.
    ASSERT_EQ(a.nodes.size(), 2u);
    const int head = a.FindNode("head");
    const int face = a.FindNode("face");
    ASSERT_GE(head, 0);
    ASSERT_GE(face, 0);
    EXPECT_EQ(a.nodes[static_cast<std::size_t>(face)].parent, head);
    EXPECT_EQ(a.roots, std::vector<int>{head});
    EXPECT_EQ(a.node_order, (std::vector<int>{head, face}));
    // Bounds in scene space include the head's translation.
    EXPECT_NEAR(a.bounds_min.y, 0.0f, 1e-6);
    EXPECT_NEAR(a.bounds_max.y, 1.0f, 1e-6);
    EXPECT_NEAR(a.bounds_min.x, -0.5f, 1e-6);
    EXPECT_EQ(a.TargetLabel(1), "Face/Face.eyeBlink_L");
  }
}

TEST(AvatarAsset, ComputesNormalsWhenTheFileHasNone) {
  const AvatarAsset a = LoadPlane(false, /*normals=*/false);
  for (const glm::vec3& n : a.meshes[0].primitives[0].normals) {
    EXPECT_NEAR(n.z, 1.0f, 1e-6);  // Counter-clockwise triangles in the z = 0 plane face +z.
  }
}

TEST(AvatarAsset, NodeWorldMatricesFollowTheHierarchy) {
  const AvatarAsset a = LoadPlane();
  AvatarState state(a);
  const glm::mat4 placement = glm::translate(glm::mat4(1.0f), glm::vec3(2, 0, 0));
  state.Update(placement);
  const glm::vec4 p = state.NodeWorld(a.FindNode("face")) * glm::vec4(0, 0, 0, 1);
  EXPECT_NEAR(p.x, 2.0f, 1e-6);
  EXPECT_NEAR(p.y, 0.5f, 1e-6);
  // Default weights reach the state.
  EXPECT_FLOAT_EQ(state.target_weights()[2], 0.5f);
}

TEST(AvatarAsset, RefusesRequiredExtensionsByName) {
  GltfBuilder b = FacePlane::Build();
  // (meshopt and KTX2 are read now: tests/gltf/extensions_test.cc.)
  b.doc()["extensionsUsed"] = {"EXT_mesh_gpu_instancing", "KHR_gaussian_splatting"};
  b.doc()["extensionsRequired"] = {"EXT_mesh_gpu_instancing", "KHR_gaussian_splatting"};
  const Status error = LoadError("instanced.glb", b.ToGlb());
  EXPECT_NE(error.message().find("instanced.glb"), std::string::npos) << error.message();
  EXPECT_NE(error.message().find("EXT_mesh_gpu_instancing, KHR_gaussian_splatting"),
            std::string::npos)
      << error.message();
}

TEST(AvatarAsset, AcceptsASupportedRequiredExtensionAndOptionalOnes) {
  GltfBuilder b = FacePlane::Build();
  b.doc()["extensionsUsed"] = {"KHR_mesh_quantization", "KHR_materials_variants"};
  b.doc()["extensionsRequired"] = {"KHR_mesh_quantization"};
  Result<AvatarAsset> a = LoadAvatarAsset(WriteTemp("quantized.gltf", b.ToGltf()));
  EXPECT_TRUE(a.ok()) << a.message();
}

TEST(AvatarAsset, ReadsNormalisedIntegerAccessors) {
  // KHR_mesh_quantization-style: the jaw delta stored as normalised shorts (-0.25 * 32767).
  GltfBuilder b = FacePlane::Build();
  std::vector<std::int16_t> shorts;
  for (const glm::vec3& d : FacePlane::JawDelta()) {
    for (int c = 0; c < 3; ++c)
      shorts.push_back(static_cast<std::int16_t>(std::lround(d[c] * 32767.0f)));
  }
  const int accessor =
      b.AddRaw(shorts.data(), shorts.size() * 2, 5122, "VEC3", FacePlane::Positions().size(), true);
  b.doc()["meshes"][0]["primitives"][0]["targets"][0]["POSITION"] = accessor;
  Result<AvatarAsset> a = LoadAvatarAsset(WriteTemp("normalized.gltf", b.ToGltf()));
  ASSERT_TRUE(a.ok()) << a.message();
  const auto& d = a->meshes[0].primitives[0].position_deltas[0];
  const auto expected = FacePlane::JawDelta();
  for (std::size_t i = 0; i < d.size(); ++i) EXPECT_NEAR(d[i].y, expected[i].y, 1e-4);
}

TEST(AvatarAsset, MalformedFilesGiveTheirError) {
  struct Case {
    std::string name;
    std::string bytes;
    std::string expect;
  };
  std::vector<Case> cases;
  const std::string glb = FacePlane::Build().ToGlb();
  cases.push_back({"truncated.glb", glb.substr(0, glb.size() - 10), "truncated"});
  cases.push_back({"tiny.glb", glb.substr(0, 12), "truncated"});
  std::string version3 = glb;
  version3[4] = 3;
  cases.push_back({"version3.glb", version3, "GLB version 3"});
  cases.push_back({"garbage.gltf", "{ this is not json", "not a JSON object"});
  cases.push_back({"array.gltf", "[1, 2]", "not a JSON object"});
  cases.push_back({"noasset.gltf", R"({"meshes": []})", "no asset.version"});
  cases.push_back({"v1.gltf", R"({"asset": {"version": "1.0"}})", "asset.version"});
  cases.push_back({"empty.gltf", R"({"asset": {"version": "2.0"}})", "nothing to draw"});
  {
    GltfBuilder b = FacePlane::Build();
    b.doc()["accessors"][0]["count"] = 100000;  // POSITION runs past its bufferView.
    cases.push_back({"overrun.gltf", b.ToGltf(), "bufferView"});
  }
  {
    GltfBuilder b = FacePlane::Build();
    b.doc()["meshes"][0]["primitives"][0]["attributes"].erase("POSITION");
    cases.push_back({"noposition.gltf", b.ToGltf(), "no POSITION"});
  }
  {
    GltfBuilder b = FacePlane::Build();
    const std::vector<std::uint32_t> bad = {0, 1, 5000};
    b.doc()["meshes"][0]["primitives"][0]["indices"] = b.AddIndices(bad);
    cases.push_back({"badindex.gltf", b.ToGltf(), "index 5000 out of range (81 vertices)"});
  }
  {
    GltfBuilder b = FacePlane::Build();
    b.doc()["meshes"][0]["extras"]["targetNames"] = {"only", "two"};
    cases.push_back({"names.gltf", b.ToGltf(), "2 names for 3 morph targets"});
  }
  {
    GltfBuilder b = FacePlane::Build();
    b.doc()["nodes"][0]["children"] = {1};  // face -> head, head -> face: a cycle with two parents.
    cases.push_back({"cycle.gltf", b.ToGltf(), "parent"});
  }
  {
    GltfBuilder b = FacePlane::Build();
    b.doc()["meshes"][0]["primitives"][0]["targets"][0]["POSITION"] = 999;
    cases.push_back({"target.gltf", b.ToGltf(), "accessor 999"});
  }
  for (const Case& c : cases) {
    const Status error = LoadError(c.name, c.bytes);
    EXPECT_NE(error.message().find(c.name), std::string::npos) << c.name << ": " << error.message();
    EXPECT_NE(error.message().find(c.expect), std::string::npos)
        << c.name << ": " << error.message();
  }
  const Status missing = LoadAvatarAsset("/nonexistent/avatar.glb").status();
  EXPECT_NE(missing.message().find("/nonexistent/avatar.glb"), std::string::npos);
}

// The GLB container through the loader (SplitGlb checks it): each way a file can be cut short or
// mislabelled is named, with the sizes and types found and what was expected.
TEST(AvatarAsset, TruncatedOrMislabelledGlbsSayWhatIsWrong) {
  const std::string glb = FacePlane::Build().ToGlb();
  std::uint32_t json_length = 0;
  std::memcpy(&json_length, glb.data() + 12, 4);
  const std::size_t bin_header = 20 + json_length;
  auto patched = [&](std::size_t at, std::string_view four) {
    std::string bytes = glb;
    bytes.replace(at, 4, four);
    return bytes;
  };
  auto u32 = [](std::uint32_t v) {
    std::string four(4, '\0');
    std::memcpy(four.data(), &v, 4);
    return four;
  };
  const std::string size = std::to_string(glb.size());
  struct Case {
    std::string name, bytes, expect;
  };
  const std::vector<Case> cases = {
      {"header.glb", std::string("glTF\x02\0\0\0", 8),
       "GLB truncated: 8 bytes, the header and the JSON chunk's header need 20"},
      {"padded.glb", glb + std::string(4, '\0'),
       "GLB header says " + size + " bytes but the file has " + std::to_string(glb.size() + 4) +
           " (truncated or padded)"},
      {"cut.glb", glb.substr(0, glb.size() - 1),
       "GLB header says " + size + " bytes but the file has " + std::to_string(glb.size() - 1)},
      {"first_bin.glb", patched(16, std::string("BIN\0", 4)),
       "the GLB's first chunk is of type 'BIN', expected JSON"},
      {"first_binary.glb", patched(16, u32(0x01020304u)),
       "the GLB's first chunk is of type 0x01020304, expected JSON"},
      {"json_long.glb", patched(12, u32(static_cast<std::uint32_t>(glb.size()))),
       "the GLB's JSON chunk (" + size + " bytes) runs past the end of the file (" + size +
           " bytes)"},
      {"second_xyzw.glb", patched(bin_header + 4, "XYZW"),
       "the GLB's second chunk is of type 'XYZW', expected BIN"},
      {"bin_long.glb", patched(bin_header, u32(static_cast<std::uint32_t>(glb.size()))),
       "the GLB's BIN chunk (" + size + " bytes) is truncated"},
  };
  for (const Case& c : cases) {
    const Status error = LoadError(c.name, c.bytes);
    EXPECT_NE(error.message().find(c.name + ": " + c.expect), std::string::npos)
        << c.name << ": " << error.message();
  }
  // A header, a JSON chunk, then fewer bytes than a chunk header (the total length says so too).
  std::string stub = glb.substr(0, bin_header) + std::string(4, '\0');
  stub.replace(8, 4, u32(static_cast<std::uint32_t>(stub.size())));
  const Status error = LoadError("stub.glb", stub);
  EXPECT_NE(error.message().find(
                "stub.glb: 4 bytes after the GLB's JSON chunk, too few for a chunk header (8)"),
            std::string::npos)
      << error.message();
}

TEST(AvatarAsset, LoadsEveryReferenceModel) {
  SKIP_WITHOUT_ASSETS_REF();
  struct Expect {
    const char* path;
    int targets;
  };
  for (const Expect& e :
       {Expect{"gltf/facecap/facecap_plain.glb", 52},
        Expect{"gltf/facecap/facecap_head_generic_mit.glb", 52},
        Expect{"gltf/khronos/SimpleMorph/SimpleMorph.glb", 2},
        Expect{"gltf/khronos/SimpleMorph/glTF/SimpleMorph.gltf", 2},
        Expect{"gltf/khronos/MorphPrimitivesTest/MorphPrimitivesTest.glb", 1},
        Expect{"gltf/khronos/MorphPrimitivesTest/glTF/MorphPrimitivesTest.gltf", 1},
        Expect{"gltf/khronos/MorphStressTest/MorphStressTest.glb", 8},
        Expect{"gltf/khronos/AnimatedMorphSphere/AnimatedMorphSphere.glb", 2},
        Expect{"gltf/khronos/AnimatedMorphCube/AnimatedMorphCube.glb", 2},
        Expect{"gltf/khronos/AnimatedMorphCube/glTF/AnimatedMorphCube.gltf", 2}}) {
    Result<AvatarAsset> a = LoadAvatarAsset(AssetsRef() / e.path);
    ASSERT_TRUE(a.ok()) << a.message();
    EXPECT_EQ(a->target_count, e.targets) << e.path;
    EXPECT_LT(a->bounds_min.x, a->bounds_max.x) << e.path;
  }
  // Names from accessors when there are no extras.targetNames (AnimatedMorphCube: "thin", "angle").
  Result<AvatarAsset> cube =
      LoadAvatarAsset(AssetsRef() / "gltf/khronos/AnimatedMorphCube/AnimatedMorphCube.glb");
  ASSERT_TRUE(cube.ok());
  EXPECT_EQ(cube->meshes[0].target_names, (std::vector<std::string>{"thin", "angle"}));
  // The textured models decode their base-colour images.
  Result<AvatarAsset> prims = LoadAvatarAsset(
      AssetsRef() / "gltf/khronos/MorphPrimitivesTest/glTF/MorphPrimitivesTest.gltf");
  ASSERT_TRUE(prims.ok());
  ASSERT_EQ(prims->images.size(), 1u);
  EXPECT_GT(prims->images[0].width, 0);
  EXPECT_EQ(prims->images[0].rgba.size(),
            static_cast<std::size_t>(prims->images[0].width * prims->images[0].height * 4));
  EXPECT_EQ(prims->materials[0].base_color_image, 0);
  EXPECT_EQ(prims->meshes[0].default_weights, std::vector<float>{0.5f});
}

TEST(AvatarAsset, FacecapPlainNeedsNoExtensionAndNamesAllTargets) {
  SKIP_WITHOUT_ASSETS_REF();
  Result<AvatarAsset> a = LoadAvatarAsset(AssetsRef() / "gltf/facecap/facecap_plain.glb");
  ASSERT_TRUE(a.ok()) << a.message();
  int named = 0;
  for (const Mesh& mesh : a->meshes) {
    for (const std::string& name : mesh.target_names) named += CanonicalArkitName(name).has_value();
  }
  EXPECT_EQ(named, 52);
  EXPECT_GE(a->FindNode("head"), 0);
}

// --- Retargeting
// -----------------------------------------------------------------------------------

TEST(Retarget, SourcesAreTheChannelsThenTheEyes) {
  for (int c = 0; c < kChannelCount; ++c) {
    EXPECT_EQ(SourceName(c), kChannels[static_cast<std::size_t>(c)].name);
    EXPECT_EQ(FindSource(SourceName(c)), c);
  }
  for (int s = kFirstEyeSource; s < kSourceCount; ++s) {
    EXPECT_EQ(CanonicalArkitName(SourceName(s)), SourceName(s)) << "eye sources are ARKit names";
    EXPECT_EQ(FindSource(SourceName(s)), s);
  }
  EXPECT_EQ(FindSource("eyeBlink_L"), kFirstEyeSource + kEyeBlinkLeft);
  EXPECT_EQ(FindSource("EyeLookOutRight"), kFirstEyeSource + kEyeLookOutRight);
  EXPECT_FALSE(FindSource("tongueOut").has_value());
  EXPECT_FALSE(FindSource("Key 1").has_value());
}

TEST(Retarget, AutomaticByArkitSpellingsWithPrefixes) {
  const AvatarAsset a = LoadPlane();
  const RetargetMap map = RetargetMap::Build(a, nullptr);
  const int jaw = *ChannelIndex("jawOpen");
  SourceWeights s{};
  s[static_cast<std::size_t>(jaw)] = 0.7f;
  s[EyeSource(kEyeBlinkLeft)] = 0.4f;
  std::vector<float> w(3);
  map.Apply(s, w);
  EXPECT_FLOAT_EQ(w[0], 0.7f);  // "jawOpen"
  EXPECT_FLOAT_EQ(w[1], 0.4f);  // "Face.eyeBlink_L"
  EXPECT_FLOAT_EQ(w[2], 0.5f);  // "MouthWide": undriven, keeps mesh.weights.
  const RetargetReport& report = map.report();
  EXPECT_EQ(report.driven_target_count, 2);
  EXPECT_EQ(report.undriven_targets, std::vector<int>{2});
  EXPECT_EQ(report.idle_channels.size(), static_cast<std::size_t>(kChannelCount - 1));
  EXPECT_TRUE(report.uses_eye_sources);
  const std::string text = report.ToString(a);
  EXPECT_NE(text.find("Face/MouthWide"), std::string::npos) << text;
  EXPECT_NE(text.find("mouthSmileLeft"), std::string::npos) << text;
}

TEST(Retarget, AllSpellingsTheIssueNames) {
  for (const char* spelling : {"eyeBlinkLeft", "eyeBlink_L", "EyeBlinkLeft", "eyeblinkleft",
                               "Head_Mesh.eyeBlink_L", "blendShape1.EyeBlinkLeft"}) {
    EXPECT_EQ(FindSource(spelling), kFirstEyeSource + kEyeBlinkLeft) << spelling;
  }
  for (const char* spelling : {"mouthSmileLeft", "mouthSmile_L", "MouthSmileLeft",
                               "Face.mouthSmile_L", "head:mouthSmileLeft"}) {
    EXPECT_EQ(FindSource(spelling), ChannelIndex("mouthSmileLeft")) << spelling;
  }
}

TEST(Retarget, MappingFileManyToManyWithGainClampAndCurves) {
  const AvatarAsset a = LoadPlane();
  Result<MappingSpec> spec = ParseMappingSpec(R"({
    "comment": "test map",
    "targets": {
      "MouthWide": {"from": {"mouthStretchLeft": 0.5, "mouthStretch_R": 0.5, "jawOpen": 0.25}, "gain": 2.0,
                    "clamp": [0.0, 0.9], "curve": {"gamma": 2.0}},
      "jawOpen": {"from": {"jawOpen": 1.0}, "curve": {"points": [[0, 0], [0.5, 0.8], [1, 1]]}},
      "NotInThisAvatar": {"from": {"cheekPuff": 1}}
    }
  })",
                                              "test.json");
  ASSERT_TRUE(spec.ok()) << spec.message();
  const RetargetMap map = RetargetMap::Build(a, &*spec);
  auto channel = [](const char* name) { return static_cast<std::size_t>(*ChannelIndex(name)); };
  std::vector<float> w(3);
  for (float jaw : {0.0f, 0.1f, 0.25f, 0.5f, 0.75f, 1.0f}) {
    for (float stretch : {0.0f, 0.3f, 1.0f}) {
      SourceWeights s{};
      s[channel("jawOpen")] = jaw;
      s[channel("mouthStretchLeft")] = stretch;
      s[channel("mouthStretchRight")] = stretch * 0.5f;
      map.Apply(s, w);
      // Independent closed forms.
      const double sum = 0.5 * stretch + 0.5 * stretch * 0.5 + 0.25 * jaw;
      const double wide = std::min(0.9, std::pow(2.0 * sum, 2.0));
      EXPECT_NEAR(w[2], wide, 1e-5) << jaw << " " << stretch;
      const double jaw_curve = jaw <= 0.5 ? 1.6 * jaw : 0.8 + 0.4 * (jaw - 0.5);
      EXPECT_NEAR(w[0], jaw_curve, 1e-5) << jaw;
      EXPECT_FLOAT_EQ(w[1], 0.0f);  // Auto rule for Face.eyeBlink_L still there; eyes at 0.
    }
  }
  EXPECT_EQ(map.report().unmatched_entries, std::vector<std::string>{"NotInThisAvatar"});
  EXPECT_TRUE(map.report().undriven_targets.empty());
  // With "auto": false only the file's targets are driven.
  Result<MappingSpec> manual = ParseMappingSpec(
      R"({"auto": false, "targets": {"MouthWide": {"from": {"jawOpen": 1}}}})", "m.json");
  ASSERT_TRUE(manual.ok()) << manual.message();
  const RetargetMap only = RetargetMap::Build(a, &*manual);
  EXPECT_EQ(only.report().driven_target_count, 1);
  EXPECT_EQ(only.report().undriven_targets, (std::vector<int>{0, 1}));
}

TEST(Retarget, SmoothstepAndClampBelowZero) {
  Curve smooth;
  smooth.kind = Curve::Kind::kSmoothstep;
  for (float x : {-0.5f, 0.0f, 0.2f, 0.5f, 0.9f, 1.0f, 1.5f}) {
    const float t = std::clamp(x, 0.0f, 1.0f);
    EXPECT_NEAR(smooth.Evaluate(x), t * t * (3 - 2 * t), 1e-6);
  }
  const AvatarAsset a = LoadPlane();
  Result<MappingSpec> spec = ParseMappingSpec(
      R"({"targets": {"MouthWide": {"from": {"mouthClose": -1.0}, "clamp": [-0.5, 1], "curve": "smoothstep"},
                      "jawOpen": {"from": {"mouthClose": -1.0}, "clamp": [-0.5, 1]}}})",
      "s.json");
  ASSERT_TRUE(spec.ok()) << spec.message();
  const RetargetMap map = RetargetMap::Build(a, &*spec);
  SourceWeights s{};
  s[static_cast<std::size_t>(*ChannelIndex("mouthClose"))] = 0.8f;
  std::vector<float> w(3);
  map.Apply(s, w);
  EXPECT_FLOAT_EQ(w[0], -0.5f);  // Linear -0.8 clamped to -0.5.
  EXPECT_FLOAT_EQ(w[2], 0.0f);   // Smoothstep of a negative input is 0.
}

TEST(Retarget, MappingErrorsNameFileTargetAndField) {
  struct Case {
    const char* text;
    const char* expect;
  };
  for (const Case& c :
       {Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpen\": 1}}}, }", "line 1"},
        Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpne\": 1}}}}",
             "target 'A': 'from': 'jawOpne' is not a channel"},
        Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpen\": \"x\"}}}}",
             "'from.jawOpen' must be a number"},
        Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpen\": 1}, \"gain\": true}}}",
             "'gain' must be a number"},
        Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpen\": 1}, \"clamp\": [1, 0]}}}",
             "'clamp' min must not exceed max"},
        Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpen\": 1}, \"curve\": \"cubic\"}}}",
             "'curve' must be"},
        Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpen\": 1}, \"curve\": {\"gamma\": -1}}}}",
             "'curve.gamma' must be > 0"},
        Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpen\": 1}, \"curve\": {\"points\": "
             "[[0,0],[0,1]]}}}}",
             "x values must increase"},
        Case{"{\"targets\": {\"A\": {\"gain\": 1}}}", "has no 'from'"},
        Case{"{\"targets\": {\"A\": {\"from\": {\"jawOpen\": 1}, \"weight\": 1}}}",
             "unknown field 'weight'"},
        Case{"{\"mapping\": {}}", "unknown top-level field 'mapping'"},
        Case{"{\"auto\": 1}", "'auto' must be true or false"}}) {
    Result<MappingSpec> spec = ParseMappingSpec(c.text, "bad.json");
    ASSERT_FALSE(spec.ok()) << c.text;
    EXPECT_NE(spec.message().find("bad.json"), std::string::npos) << spec.message();
    EXPECT_NE(spec.message().find(c.expect), std::string::npos) << spec.message();
  }
}

TEST(Retarget, TheExampleMapInTheReadmeParses) {
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  ASSERT_NE(source, nullptr);
  const std::filesystem::path example =
      std::filesystem::path(source) / "client/viewer/maps/example.json";
  Result<MappingSpec> spec = LoadMappingSpec(example);
  ASSERT_TRUE(spec.ok()) << spec.message();
  EXPECT_FALSE(spec->entries.empty());
  // The README shows this very file (it once showed another map, which drove nothing on the
  // model it named).
  std::ifstream readme_in(std::filesystem::path(source) / "client/viewer/README.md");
  std::stringstream readme;
  readme << readme_in.rdbuf();
  const std::string text = readme.str();
  const auto at = text.find("`client/viewer/maps/example.json`");
  ASSERT_NE(at, std::string::npos);
  const auto begin = text.find("```json\n", at);
  ASSERT_NE(begin, std::string::npos);
  const auto end = text.find("```", begin + 8);
  ASSERT_NE(end, std::string::npos);
  std::ifstream file_in(example);
  const nlohmann::json in_file = nlohmann::json::parse(file_in);
  const nlohmann::json in_readme = nlohmann::json::parse(text.substr(begin + 8, end - begin - 8));
  EXPECT_EQ(in_readme, in_file) << "client/viewer/README.md's example differs from example.json";
}

TEST(Retarget, FacecapAutoMappingDrivesAllChannels) {
  SKIP_WITHOUT_ASSETS_REF();
  Result<AvatarAsset> a = LoadAvatarAsset(AssetsRef() / "gltf/facecap/facecap_plain.glb");
  ASSERT_TRUE(a.ok()) << a.message();
  const RetargetMap map = RetargetMap::Build(*a, nullptr);
  EXPECT_TRUE(map.report().idle_channels.empty());
  // 28 channels + 10 eye sources have a target each; eyeSquint, eyeWide, noseSneer, jaw sideways
  // etc. don't.
  EXPECT_EQ(map.report().driven_target_count, kSourceCount);
  EXPECT_EQ(map.report().undriven_targets.size(), static_cast<std::size_t>(52 - kSourceCount));
}

// --- CSV playback
// ----------------------------------------------------------------------------------

TEST(CoeffPlayback, InterpolatesBetweenRowsAndLoops) {
  Result<CoeffPlayback> p = CoeffPlayback::Parse(
      "t,x.jawOpen,x.browInnerUp,other\n1.0,0.0,1.0,5\n1.5,1.0,0.5,6\n2.0,0.5,0.0,7\n", "c.csv");
  ASSERT_TRUE(p.ok()) << p.message();
  EXPECT_DOUBLE_EQ(p->duration(), 1.0);
  const std::size_t jaw = static_cast<std::size_t>(*ChannelIndex("jawOpen"));
  const std::size_t brow = static_cast<std::size_t>(*ChannelIndex("browInnerUp"));
  EXPECT_TRUE(p->has_channel(static_cast<int>(jaw)));
  EXPECT_FALSE(p->has_channel(*ChannelIndex("cheekPuff")));
  ChannelWeights w{};
  p->Sample(0.25, false, &w);
  EXPECT_NEAR(w[jaw], 0.5, 1e-6);
  EXPECT_NEAR(w[brow], 0.75, 1e-6);
  p->Sample(0.75, false, &w);
  EXPECT_NEAR(w[jaw], 0.75, 1e-6);
  p->Sample(5.0, false, &w);  // Holds the last row.
  EXPECT_NEAR(w[jaw], 0.5, 1e-6);
  p->Sample(1.25, true, &w);  // Loops: 1.25 -> 0.25.
  EXPECT_NEAR(w[jaw], 0.5, 1e-6);
  p->Sample(-0.75, true, &w);  // -0.75 -> 0.25.
  EXPECT_NEAR(w[jaw], 0.5, 1e-6);
  EXPECT_FLOAT_EQ(w[static_cast<std::size_t>(*ChannelIndex("cheekPuff"))], 0.0f);
}

TEST(CoeffPlayback, AcceptsArkitSpellingsInColumnNames) {
  Result<CoeffPlayback> p =
      CoeffPlayback::Parse("t,x.mouthSmile_L,x.BrowDownRight\n0,0.2,0.3\n", "c.csv");
  ASSERT_TRUE(p.ok()) << p.message();
  EXPECT_TRUE(p->has_channel(*ChannelIndex("mouthSmileLeft")));
  EXPECT_TRUE(p->has_channel(*ChannelIndex("browDownRight")));
}

TEST(CoeffPlayback, ErrorsNameFileLineAndColumn) {
  struct Case {
    const char* text;
    const char* expect;
  };
  for (const Case& c :
       {Case{"x.jawOpen\n0.5\n", "'t'"},
        Case{"t,x.jawOpne\n0,0.5\n", "c.csv:1: column 'x.jawOpne'"},
        Case{"t,x.jawOpen,x.JawOpen\n0,1,1\n", "appears twice"},
        Case{"t,y\n0,1\n", "no 'x.<channel>' columns"},
        Case{"t,x.jawOpen\n0,0.5\n1,abc\n", "c.csv:3"},
        Case{"t,x.jawOpen\n0,0.5\n0,0.6\n", "c.csv:3"}, Case{"t,x.jawOpen\n", "no data rows"}}) {
    Result<CoeffPlayback> p = CoeffPlayback::Parse(c.text, "c.csv");
    ASSERT_FALSE(p.ok()) << c.text;
    EXPECT_NE(p.message().find(c.expect), std::string::npos) << p.message();
  }
}

TEST(CoeffPlayback, ReadsArkitCurveExportsToo) {
  // Face Cap style: `time,<names>` with _L/_R spellings; non-channel columns (eyes) ignored.
  Result<CoeffPlayback> p = CoeffPlayback::Parse(
      "time,jawOpen,mouthSmile_L,eyeBlink_L\n0.5,0.0,0.2,1\n1.5,1.0,0.4,0\n", "facecap.csv");
  ASSERT_TRUE(p.ok()) << p.message();
  EXPECT_DOUBLE_EQ(p->duration(), 1.0);
  ChannelWeights w{};
  p->Sample(0.25, false, &w);
  EXPECT_NEAR(w[static_cast<std::size_t>(*ChannelIndex("jawOpen"))], 0.25, 1e-6);
  EXPECT_NEAR(w[static_cast<std::size_t>(*ChannelIndex("mouthSmileLeft"))], 0.25, 1e-6);
  EXPECT_FALSE(p->has_channel(*ChannelIndex("cheekPuff")));
  // Neither format: the error names the file.
  Result<CoeffPlayback> bad = CoeffPlayback::Parse("a,b\n1,2\n", "what.csv");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("what.csv"), std::string::npos) << bad.message();
}

TEST(AvatarAsset, ReadsVertexColoursAsRgbaAndRefusesOtherShapes) {
  const std::size_t n = FacePlane::Positions().size();
  for (int components : {3, 4}) {
    GltfBuilder b = FacePlane::Build();
    std::vector<float> colours;
    for (std::size_t v = 0; v < n; ++v) {
      colours.insert(colours.end(), {0.25f, 0.5f, static_cast<float>(v) / n});
      if (components == 4) colours.push_back(0.75f);
    }
    b.doc()["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] =
        b.AddFloats(colours, components);
    const auto path = WriteTemp("colour" + std::to_string(components) + ".glb", b.ToGlb());
    Result<AvatarAsset> a = LoadAvatarAsset(path);
    ASSERT_TRUE(a.ok()) << a.message();
    const Primitive& p = a->meshes[0].primitives[0];
    ASSERT_EQ(p.colors.size(), n);
    EXPECT_FLOAT_EQ(p.colors[3].r, 0.25f);
    EXPECT_FLOAT_EQ(p.colors[3].g, 0.5f);
    EXPECT_FLOAT_EQ(p.colors[3].b, 3.0f / n);
    EXPECT_FLOAT_EQ(p.colors[3].a, components == 4 ? 0.75f : 1.0f);  // RGB: opaque.
  }
  // Without COLOR_0 there are no colours; with a VEC2 or a missing accessor, a clear error.
  EXPECT_TRUE(LoadPlane().meshes[0].primitives[0].colors.empty());
  GltfBuilder vec2 = FacePlane::Build();
  vec2.doc()["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] =
      vec2.AddFloats(std::vector<float>(2 * n, 0.5f), 2);
  Status bad = LoadError("colour2.glb", vec2.ToGlb());
  EXPECT_NE(bad.message().find("COLOR_0: expected VEC3 or VEC4"), std::string::npos)
      << bad.message();
  GltfBuilder missing = FacePlane::Build();
  missing.doc()["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = 999;
  bad = LoadError("colour999.glb", missing.ToGlb());
  EXPECT_NE(bad.message().find("COLOR_0: accessor 999 does not exist"), std::string::npos)
      << bad.message();
}

TEST(CoeffPlayback, HoldsTheLastValuesWhereALiveLinkTakeLostTracking) {
  // Live Link Face's export: while tracking is lost a row is `<timecode>,0` (2 cells).
  const std::string header = "Timecode,BlendShapeCount,JawOpen,MouthSmileLeft";
  Result<CoeffPlayback> p = CoeffPlayback::Parse(header +
                                                     "\n00:00:00:00.000,2,0.2,0.1"
                                                     "\n00:00:00:30.000,0"
                                                     "\n00:00:01:00.000,2,0.8,0.5\n",
                                                 "take.csv");
  ASSERT_TRUE(p.ok()) << p.message();
  EXPECT_DOUBLE_EQ(p->duration(), 1.0);
  ChannelWeights w{};
  const auto jaw = static_cast<std::size_t>(*ChannelIndex("jawOpen"));
  p->Sample(0.5, false, &w);  // The lost row holds the last tracked value.
  EXPECT_NEAR(w[jaw], 0.2, 1e-6);
  p->Sample(0.75, false, &w);  // Halfway from the held row to the next tracked one.
  EXPECT_NEAR(w[jaw], 0.5, 1e-6);
  // In the project's own `t,x.<name>` format a short row is still an error naming its line.
  Result<CoeffPlayback> ours = CoeffPlayback::Parse("t,x.jawOpen\n0,0.5\n1\n", "ours.csv");
  ASSERT_FALSE(ours.ok());
  EXPECT_NE(ours.message().find("ours.csv:3: expected 2 cells as in the header, got 1"),
            std::string::npos)
      << ours.message();
}

TEST(CoeffPlayback, PlaysTheReferenceTakes) {
  SKIP_WITHOUT_ASSETS_REF();
  // A Live Link Face export: the first sample is the first row's JawOpen cell.
  const auto path = AssetsRef() / "curves/livelinkface/alex_rom_3.csv";
  Result<CoeffPlayback> take = CoeffPlayback::Load(path);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_GT(take->duration(), 100.0);
  Result<CsvTable> table = CsvTable::Load(path);
  ASSERT_TRUE(table.ok());
  const auto jaw_column = table->Column("JawOpen");
  ASSERT_TRUE(jaw_column.has_value());
  ChannelWeights w{};
  take->Sample(0.0, false, &w);
  EXPECT_NEAR(w[static_cast<std::size_t>(*ChannelIndex("jawOpen"))],
              std::stod(table->Cell(0, *jaw_column)), 1e-6);
  Result<CoeffPlayback> facecap =
      CoeffPlayback::Load(AssetsRef() / "curves/facecap/facecap_weights.csv");
  ASSERT_TRUE(facecap.ok()) << facecap.message();
  EXPECT_TRUE(facecap->has_channel(*ChannelIndex("browDownLeft")));
}

// --- Procedural eyes
// -------------------------------------------------------------------------------

TEST(ProceduralEyes, BlinkRateAndShapeMatchTheOptions) {
  ProceduralEyesOptions options;
  options.seed = 7;
  ProceduralEyes eyes(options);
  SourceWeights s{};
  s[0] = 0.42f;
  const double dt = 1.0 / 240.0;
  const double seconds = 600.0;
  double closed_time = 0.0;
  float peak = 0.0f;
  for (int i = 0; i < static_cast<int>(seconds / dt); ++i) {
    eyes.Update(dt, &s);
    const float blink = s[EyeSource(kEyeBlinkLeft)];
    EXPECT_EQ(blink, s[EyeSource(kEyeBlinkRight)]);
    ASSERT_GE(blink, 0.0f);
    ASSERT_LE(blink, 1.0f);
    peak = std::max(peak, blink);
    closed_time += blink * dt;
    for (int k = kFirstEyeSource + 2; k < kSourceCount; ++k) {
      ASSERT_LE(s[static_cast<std::size_t>(k)], options.amplitude + 1e-6);
    }
  }
  EXPECT_FLOAT_EQ(s[0], 0.42f) << "channels are left alone";
  // Mean interval 4 s -> ~150 blinks in 600 s; the count of a renewal process with uniform [2, 6]
  // intervals has sd ~ sqrt(150) * (1.15 / 4) ~ 3.5.
  EXPECT_NEAR(eyes.blink_count(), 150, 20);
  EXPECT_GT(peak, 0.95f);
  // Each blink is a triangle of area duration / 2.
  EXPECT_NEAR(closed_time, eyes.blink_count() * options.blink_duration_s / 2.0, 0.05 * closed_time);
  // Mean fixation 1.2 s -> ~500 saccades.
  EXPECT_NEAR(eyes.saccade_count(), 500, 50);
}

TEST(ProceduralEyes, SameSeedSameEyesOtherSeedOtherEyes) {
  ProceduralEyesOptions options;
  ProceduralEyes a(options), b(options);
  options.seed = 2;
  ProceduralEyes c(options);
  SourceWeights sa{}, sb{}, sc{};
  bool differ = false;
  for (int i = 0; i < 2000; ++i) {
    a.Update(0.01, &sa);
    b.Update(0.01, &sb);
    c.Update(0.01, &sc);
    ASSERT_EQ(sa, sb);
    differ = differ || sa != sc;
  }
  EXPECT_TRUE(differ);
}

TEST(ProceduralEyes, OptionsAreValidated) {
  ProceduralEyesOptions options;
  std::string why;
  EXPECT_TRUE(options.IsValid(&why));
  options.amplitude = 2.0;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_NE(why.find("amplitude"), std::string::npos);
}

// The project's avatars: the procedural eyes reach their lids and eyes through the automatic
// rules (a blink of the eye sources closes both lids' eyeBlink targets, a gaze to the avatar's
// left turns the left eye out and the right eye in), and every channel drives some target.
TEST(ProceduralEyes, DriveTheProjectAvatarsLidsAndEyes) {
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  ASSERT_NE(source, nullptr);
  const std::filesystem::path path =
      std::filesystem::path(source) / "assets/face/facecast_face_a.glb";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "project avatars absent";
  Result<AvatarAsset> asset = LoadAvatarAsset(path);
  ASSERT_TRUE(asset.ok()) << asset.message();
  const RetargetMap map = RetargetMap::Build(*asset, nullptr);
  EXPECT_TRUE(map.report().uses_eye_sources);
  EXPECT_TRUE(map.report().idle_channels.empty());
  auto weight_of = [&](const std::string& label, const std::vector<float>& weights) {
    for (int t = 0; t < asset->target_count; ++t) {
      if (asset->TargetLabel(t) == label) return weights[static_cast<std::size_t>(t)];
    }
    ADD_FAILURE() << "no target " << label;
    return -1.0f;
  };
  // Run the eyes until a blink is at its deepest and the gaze has moved.
  ProceduralEyesOptions options;
  options.seed = 3;
  ProceduralEyes eyes(options);
  SourceWeights sources{};
  std::vector<float> weights(static_cast<std::size_t>(asset->target_count));
  float deepest = 0.0f, turned_out = 0.0f;
  for (int frame = 0; frame < 60 * 10; ++frame) {
    eyes.Update(1.0 / 60.0, &sources);
    map.Apply(sources, weights);
    const float blink = weight_of("facecast_face_a_eyelids/eyeBlinkLeft", weights);
    EXPECT_EQ(blink, weight_of("facecast_face_a_eyelids/eyeBlinkRight", weights));
    EXPECT_FLOAT_EQ(blink, sources[kFirstEyeSource + kEyeBlinkLeft]);
    deepest = std::max(deepest, blink);
    if (eyes.gaze_yaw() > 0.1) {
      // Looking to its left: the left eye out, the right eye in, by the same amount.
      const float out = weight_of("facecast_face_a_eyes/eyeLookOutLeft", weights);
      EXPECT_FLOAT_EQ(out, weight_of("facecast_face_a_eyes/eyeLookInRight", weights));
      EXPECT_EQ(weight_of("facecast_face_a_eyes/eyeLookInLeft", weights), 0.0f);
      turned_out = std::max(turned_out, out);
    }
  }
  EXPECT_GT(eyes.blink_count(), 0);
  EXPECT_GT(deepest, 0.9f);
  EXPECT_GT(turned_out, 0.1f);
}

// --- Morphing, skinning, selection
// -----------------------------------------------------------------

TEST(MorphCpu, MatchesTheClosedFormOfTheFacePlane) {
  const AvatarAsset a = LoadPlane();
  const Primitive& p = a.meshes[0].primitives[0];
  std::vector<glm::vec3> pos(p.vertex_count()), nrm(p.vertex_count());
  const std::vector<float> w = {0.6f, 1.0f, 0.5f};
  MorphCpu(p, w, pos, nrm);
  const auto base = FacePlane::Positions();
  for (std::size_t v = 0; v < base.size(); ++v) {
    glm::vec3 expected = base[v];
    if (base[v].y < 0) expected += glm::vec3(0.5f * 0.2f * base[v].x, -0.6f * 0.25f, 0.0f);
    if (v == std::size_t{FacePlane::kGrid - 1} * FacePlane::kGrid) expected.x += 0.1f;
    EXPECT_NEAR(pos[v].x, expected.x, 1e-6);
    EXPECT_NEAR(pos[v].y, expected.y, 1e-6);
    EXPECT_NEAR(glm::length(nrm[v]), 1.0f, 1e-6);
  }
}

TEST(SkinCpu, TwoJointsBlendLinearly) {
  Primitive p;
  p.positions = {glm::vec3(1, 0, 0), glm::vec3(1, 0, 0)};
  p.normals = {glm::vec3(0, 0, 1), glm::vec3(0, 0, 1)};
  p.joints = {glm::u16vec4(0, 1, 0, 0), glm::u16vec4(1, 0, 0, 0)};
  p.joint_weights = {glm::vec4(0.5f, 0.5f, 0, 0), glm::vec4(1, 0, 0, 0)};
  const std::vector<glm::mat4> joints = {glm::mat4(1.0f),
                                         glm::translate(glm::mat4(1.0f), glm::vec3(0, 2, 0))};
  std::vector<glm::vec3> pos = p.positions, nrm = p.normals;
  SkinCpu(p, joints, pos, nrm);
  EXPECT_NEAR(pos[0].y, 1.0f, 1e-6);
  EXPECT_NEAR(pos[1].y, 2.0f, 1e-6);
}

TEST(SelectActiveTargets, KeepsNonZeroAndTheStrongestWhenFull) {
  const std::vector<float> w = {0.0f, 0.3f, -0.9f, 0.0f, 0.5f, 0.1f};
  std::vector<int> scratch(w.size()), idx(3);
  std::vector<float> aw(3);
  const int n = SelectActiveTargets(w, 1e-5f, scratch, idx, aw);
  ASSERT_EQ(n, 3);
  std::vector<int> got(idx.begin(), idx.end());
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, (std::vector<int>{1, 2, 4}));  // 0.1 is the weakest of four non-zero.
  for (int i = 0; i < n; ++i)
    EXPECT_EQ(aw[static_cast<std::size_t>(i)],
              w[static_cast<std::size_t>(idx[static_cast<std::size_t>(i)])]);
  std::vector<int> idx6(6);
  std::vector<float> aw6(6);
  EXPECT_EQ(SelectActiveTargets(w, 1e-5f, scratch, idx6, aw6), 4);
}

// --- Layout and head pose
// --------------------------------------------------------------------------

TEST(SceneLayout, SlotsAreCentredAndAvatarsNormalised) {
  const AvatarAsset a = LoadPlane();
  EXPECT_FLOAT_EQ(SlotCentre(0, 1).x, 0.0f);
  EXPECT_FLOAT_EQ(SlotCentre(0, 2).x, -0.5f * kSlotSpacing);
  EXPECT_FLOAT_EQ(SlotCentre(1, 2).x, 0.5f * kSlotSpacing);
  const glm::mat4 m = SlotPlacement(a, 1, 3, glm::mat4(1.0f));
  // The plane's centre (0, 0.5, 0) lands on the slot centre; its 1-unit extent stays 1.
  const glm::vec4 centre = m * glm::vec4(0, 0.5f, 0, 1);
  EXPECT_NEAR(centre.x, SlotCentre(1, 3).x, 1e-6);
  EXPECT_NEAR(centre.y, 0.0f, 1e-6);
  const glm::vec4 top = m * glm::vec4(0, 1.0f, 0, 1);
  EXPECT_NEAR(top.y, 0.5f, 1e-6);
}

TEST(HeadPose, IdentityIsIdentityAndYawTurnsTheAvatarToItsLeft) {
  HeadPose pose;
  const glm::vec3 pivot(0, 0.5f, 0);
  const glm::mat4 identity = HeadPoseTransform(pose, pose, pivot, 4.0f);
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 4; ++r) EXPECT_NEAR(identity[c][r], c == r ? 1.0f : 0.0f, 1e-6);
  }
  // The participant turns 90 degrees to their left (about +y): their nose (-z) points to -x.
  const glm::quat q = glm::angleAxis(glm::radians(90.0f), glm::vec3(0, 1, 0));
  EXPECT_NEAR((q * glm::vec3(0, 0, -1)).x, -1.0f, 1e-6);
  pose.rotation_wxyz = {q.w, q.x, q.y, q.z};
  const glm::mat4 turned = HeadPoseTransform(pose, HeadPose{}, pivot, 4.0f);
  // The avatar faces the viewer (+z); its left is the viewer's right (+x): its nose goes to +x.
  const glm::vec3 nose = glm::vec3(turned * glm::vec4(pivot + glm::vec3(0, 0, 1), 1.0f)) - pivot;
  EXPECT_NEAR(nose.x, 1.0f, 1e-5);
  // Looking down (pitch about +x by -30 degrees: the nose goes to -y): the avatar looks down too.
  const glm::quat down = glm::angleAxis(glm::radians(-30.0f), glm::vec3(1, 0, 0));
  EXPECT_LT((down * glm::vec3(0, 0, -1)).y, 0.0f);
  pose.rotation_wxyz = {down.w, down.x, down.y, down.z};
  const glm::vec3 nose_down = glm::vec3(HeadPoseTransform(pose, HeadPose{}, pivot, 4.0f) *
                                        glm::vec4(pivot + glm::vec3(0, 0, 1), 1.0f)) -
                              pivot;
  EXPECT_NEAR(nose_down.y, -0.5f, 1e-5);
  // Position: relative to the reference, mirrored like the rotation, clamped, scaled.
  HeadPose moved, reference;
  moved.position_m = {0.05f, 1.70f, 2.0f};
  reference.position_m = {0.0f, 1.60f, 0.0f};
  const glm::vec3 offset =
      glm::vec3(HeadPoseTransform(moved, reference, pivot, 4.0f) * glm::vec4(pivot, 1.0f)) - pivot;
  EXPECT_NEAR(offset.x, -0.2f, 1e-5);
  EXPECT_NEAR(offset.y, 0.4f, 1e-5);
  EXPECT_NEAR(offset.z, -1.2f, 1e-5);  // 2 m clamped to 0.3 m, mirrored, x4.
}

TEST(OrbitCamera, FramesAllSlotsAndOrbits) {
  OrbitCamera camera;
  camera.Frame(4, 16.0f / 9.0f);
  const glm::mat4 vp = camera.Projection(16.0f / 9.0f) * camera.View();
  for (int slot = 0; slot < 4; ++slot) {
    for (float dx : {-0.5f, 0.5f}) {
      const glm::vec4 clip = vp * glm::vec4(SlotCentre(slot, 4) + glm::vec3(dx, 0.5f, 0), 1.0f);
      EXPECT_LT(std::fabs(clip.x / clip.w), 1.0f);
      EXPECT_LT(std::fabs(clip.y / clip.w), 1.0f);
    }
  }
  const float distance = glm::length(camera.Eye() - camera.target);
  camera.Rotate(300.0f, 100.0f);
  EXPECT_NEAR(glm::length(camera.Eye() - camera.target), distance, 1e-4);
  EXPECT_NEAR(camera.yaw_deg, -90.0f, 1e-4);
  camera.Zoom(1.0f);
  EXPECT_NEAR(camera.distance, distance * 0.9f, 1e-4);
}

TEST(LabelBuilder, TrianglesCoverTheTextWidth) {
  LabelBuilder builder;
  std::vector<LabelVertex> out(4096);
  const int n = builder.Build("alice", 10.0f, 20.0f, 2.0f, out, 0);
  ASSERT_GT(n, 0);
  EXPECT_EQ(n % 6, 0);
  float lo = 1e9f, hi = -1e9f;
  for (int i = 0; i < n; ++i) {
    lo = std::min(lo, out[static_cast<std::size_t>(i)].x);
    hi = std::max(hi, out[static_cast<std::size_t>(i)].x);
  }
  EXPECT_GE(lo, 10.0f);
  EXPECT_NEAR(hi - 10.0f, LabelBuilder::Width("alice", 2.0f), 2.0f * 2.0f);
  // Never past the buffer.
  std::vector<LabelVertex> small(12);
  EXPECT_LE(builder.Build("a long label", 0, 0, 1, small, 0), 12);
}

TEST(ParticipantRoster, AssignsAvatarsRoundRobinInJoinOrderAndKeepsThem) {
  ParticipantRoster roster(2);
  EXPECT_TRUE(roster.Join(7));
  EXPECT_TRUE(roster.Join(3));
  EXPECT_FALSE(roster.Join(7));
  EXPECT_TRUE(roster.Join(9));
  ASSERT_EQ(roster.entries().size(), 3u);
  EXPECT_EQ(roster.entries()[0].avatar, 0);
  EXPECT_EQ(roster.entries()[1].avatar, 1);
  EXPECT_EQ(roster.entries()[2].avatar, 0);
  EXPECT_EQ(roster.entries()[1].label, "participant 3");
  EXPECT_TRUE(roster.Leave(3));
  EXPECT_FALSE(roster.Leave(3));
  // 9 keeps its avatar; the next to join continues the round.
  EXPECT_EQ(roster.entries()[1].participant_id, 9u);
  EXPECT_EQ(roster.entries()[1].avatar, 0);
  EXPECT_TRUE(roster.Join(11));
  EXPECT_EQ(roster.entries()[2].avatar, 1);
}

TEST(ParticipantRoster, LostGroupsAndHeadPoseHoldTheirLastGoodValues) {
  ParticipantRoster::Entry entry;
  Frame frame;
  frame.weights.fill(0.25f);
  frame.head.position_m = {0.1f, 1.6f, 0.0f};
  ParticipantRoster::Apply(frame, &entry);
  EXPECT_FLOAT_EQ(entry.weights[0], 0.25f);
  EXPECT_TRUE(entry.has_reference);
  EXPECT_FLOAT_EQ(entry.reference.position_m[1], 1.6f);
  // The camera loses the mouth and the head tracker drops: the lower face and the pose hold.
  frame.weights.fill(0.75f);
  frame.head.position_m = {9.0f, 9.0f, 9.0f};
  frame.flags = kLowerFaceLost | kHeadPoseLost;
  ParticipantRoster::Apply(frame, &entry);
  EXPECT_FLOAT_EQ(entry.weights[0], 0.75f);  // upper: new
  EXPECT_FLOAT_EQ(entry.weights[static_cast<std::size_t>(kFirstLowerChannel)],
                  0.25f);  // lower: held
  EXPECT_FLOAT_EQ(entry.head.position_m[0], 0.1f);
  // The gauges lose contact instead.
  frame.weights.fill(0.5f);
  frame.flags = kUpperFaceNoContact;
  ParticipantRoster::Apply(frame, &entry);
  EXPECT_FLOAT_EQ(entry.weights[0], 0.75f);
  EXPECT_FLOAT_EQ(entry.weights[static_cast<std::size_t>(kChannelCount - 1)], 0.5f);
  EXPECT_FLOAT_EQ(entry.head.position_m[0], 9.0f);
  EXPECT_FLOAT_EQ(entry.reference.position_m[0], 0.1f) << "the reference is the first pose";
}

// --- Rigged full bodies
// -------------------------------------------------------------------------

// Skinned vertices as the state places them (CPU morphing + skinning).
std::vector<glm::vec3> Skinned(const AvatarState& state) {
  const AvatarAsset& asset = state.asset();
  const Primitive& p = asset.meshes[0].primitives[0];
  std::vector<glm::vec3> pos(p.vertex_count()), nrm(p.vertex_count());
  MorphCpu(p, {}, pos, nrm);
  SkinCpu(p, state.JointMatrices(0), pos, nrm);
  return pos;
}

TEST(RiggedBody, HeadAndNeckAreFoundByNameInEveryNaming) {
  for (const std::string prefix : {"mixamorig:", "", "J_Bip_C_", "CC_Base_"}) {
    const AvatarAsset asset = [&] {
      Result<AvatarAsset> a =
          LoadAvatarAsset(WriteTemp("rigged.glb", testing::RiggedBody::Build(prefix).ToGlb()));
      EXPECT_TRUE(a.ok()) << a.message();
      return std::move(a).value();
    }();
    ASSERT_GE(asset.head_joint, 0) << prefix;
    EXPECT_EQ(asset.nodes[static_cast<std::size_t>(asset.head_joint)].name, prefix + "Head");
    ASSERT_GE(asset.neck_joint, 0) << prefix;
    EXPECT_EQ(asset.nodes[static_cast<std::size_t>(asset.neck_joint)].name, prefix + "Neck");
  }
  // Not a joint, not found: a head-only avatar's node "head" stays a plain node.
  EXPECT_EQ(LoadPlane().head_joint, -1);
}

TEST(RiggedBody, FramingIsByTheFaceNotTheBody) {
  Result<AvatarAsset> a =
      LoadAvatarAsset(WriteTemp("rigged.glb", testing::RiggedBody::Build().ToGlb()));
  ASSERT_TRUE(a.ok()) << a.message();
  // The face bounds are the head quad's: x +-0.1, y 1.5..1.75, z 0.1; the body reaches y 0.2.
  EXPECT_NEAR(a->face_min.x, -0.1f, 1e-6f);
  EXPECT_NEAR(a->face_max.x, 0.1f, 1e-6f);
  EXPECT_NEAR(a->face_min.y, 1.5f, 1e-6f);
  EXPECT_NEAR(a->face_max.y, 1.75f, 1e-6f);
  EXPECT_NEAR(a->bounds_min.y, 0.2f, 1e-6f);
  // Framed: the face and 0.6 of its height below for neck and shoulders (y 1.35..1.75) is one unit.
  EXPECT_NEAR(NormalisingScale(*a), 1.0f / 0.4f, 1e-4f);
  EXPECT_NEAR(AssetCentre(*a).y, 1.55f, 1e-6f);
}

TEST(RiggedBody, HeadPoseTurnsTheHeadAndNotTheBody) {
  Result<AvatarAsset> a =
      LoadAvatarAsset(WriteTemp("rigged.glb", testing::RiggedBody::Build().ToGlb()));
  ASSERT_TRUE(a.ok()) << a.message();
  AvatarState state(*a);
  ASSERT_TRUE(state.rigged());
  state.Update(glm::mat4(1.0f));
  const std::vector<glm::vec3> rest = Skinned(state);
  const std::vector<glm::vec3> bind = testing::RiggedBody::Positions();
  for (std::size_t v = 0; v < bind.size(); ++v)
    EXPECT_NEAR(glm::length(rest[v] - bind[v]), 0.0f, 1e-6f);
  // A 40 degree yaw: the neck and head pivots lie on the y axis, so the head ends turned by 40
  // degrees about that axis whatever the split, and the body does not move.
  const glm::quat yaw = glm::angleAxis(glm::radians(40.0f), glm::vec3(0, 1, 0));
  state.SetHeadRotation(yaw);
  state.Update(glm::mat4(1.0f));
  const std::vector<glm::vec3> turned = Skinned(state);
  for (std::size_t v = 0; v < bind.size(); ++v) {
    const glm::vec3 want = testing::RiggedBody::IsHead(v) ? yaw * bind[v] : bind[v];
    EXPECT_NEAR(glm::length(turned[v] - want), 0.0f, 1e-5f) << "vertex " << v;
  }
  // A 30 degree nod (pitch about x): the neck takes kNeckShare about its pivot (y 1.45), the head
  // the rest about its own (moved) pivot. Closed form for a head vertex.
  const glm::quat nod = glm::angleAxis(glm::radians(30.0f), glm::vec3(1, 0, 0));
  state.SetHeadRotation(nod);
  state.Update(glm::mat4(1.0f));
  const std::vector<glm::vec3> nodded = Skinned(state);
  const glm::quat neck = glm::angleAxis(glm::radians(30.0f * kNeckShare), glm::vec3(1, 0, 0));
  const glm::quat head =
      glm::angleAxis(glm::radians(30.0f * (1.0f - kNeckShare)), glm::vec3(1, 0, 0));
  const glm::vec3 neck_at(0.0f, 1.45f, 0.0f);
  const glm::vec3 head_at = neck_at + neck * glm::vec3(0.0f, 0.1f, 0.0f);
  for (std::size_t v = 0; v < bind.size(); ++v) {
    glm::vec3 want = bind[v];
    if (testing::RiggedBody::IsHead(v)) {
      want = neck_at + neck * (want - neck_at);
      want = head_at + head * (want - head_at);
    }
    EXPECT_NEAR(glm::length(nodded[v] - want), 0.0f, 1e-5f) << "vertex " << v;
  }
}

}  // namespace
}  // namespace facecast::viewer
