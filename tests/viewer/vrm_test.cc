// Driving VRM expressions (retarget.h): channel weights -> expression weights (the default preset
// table, perfect sync one to one, the mapping file's "expressions") -> morph weights (the binds),
// against hand computations; isBinary and the VRM 1.0 overrides; the per-frame path allocates
// nothing. The VRM files are our generator's (capture/face ConvertGlbToVrm on the committed avatar)
// and hand-written ones on the face plane.
#include <gtest/gtest.h>

#include <cstdlib>
#include <glm/gtc/quaternion.hpp>

#include "counting_allocator.h"
#include "facecast/capture/face/vrm_export.h"
#include "facecast/shared/files.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/retarget.h"
#include "test_gltf.h"

namespace facecast::viewer {
namespace {

using Json = nlohmann::json;

AvatarAsset GeneratedVrm(int version, bool perfect_sync) {
  const char* dir = std::getenv("FACECAST_SOURCE_DIR");
  Result<std::string> glb =
      ReadFile(std::filesystem::path(dir ? dir : ".") / "assets/face/facecast_face_a.glb");
  EXPECT_TRUE(glb.ok()) << glb.message();
  capture::face::VrmExportOptions options;
  options.version = version;
  options.perfect_sync = perfect_sync;
  Result<std::string> vrm = capture::face::ConvertGlbToVrm(glb.ok() ? *glb : "", options);
  EXPECT_TRUE(vrm.ok()) << vrm.message();
  Result<AvatarAsset> asset = ParseAvatarAsset(vrm.ok() ? *vrm : "", "generated.vrm", ".");
  EXPECT_TRUE(asset.ok()) << asset.message();
  return asset.ok() ? std::move(asset).value() : AvatarAsset{};
}

int Target(const AvatarAsset& asset, std::string_view name) {
  for (const Mesh& mesh : asset.meshes) {
    for (std::size_t t = 0; t < mesh.target_names.size(); ++t)
      if (mesh.target_names[t] == name) return mesh.first_target + static_cast<int>(t);
  }
  ADD_FAILURE() << "no target " << name;
  return 0;
}

void Set(SourceWeights* s, std::string_view name, float v) {
  (*s)[static_cast<std::size_t>(*FindSource(name))] = v;
}

TEST(VrmDriving, DefaultPresetsThroughTheBindsMatchAHandComputation) {
  for (int version : {0, 1}) {
    const AvatarAsset asset = GeneratedVrm(version, false);
    ASSERT_TRUE(asset.vrm.present());
    const RetargetMap map = RetargetMap::Build(asset, nullptr);
    EXPECT_FALSE(map.report().perfect_sync);
    SourceWeights s{};
    Set(&s, "jawOpen", 0.6f);
    Set(&s, "mouthSmileLeft", 0.4f);
    Set(&s, "mouthSmileRight", 0.2f);
    Set(&s, "mouthStretchLeft", 0.3f);
    Set(&s, "mouthStretchRight", 0.1f);
    Set(&s, "browDownLeft", 0.5f);
    Set(&s, "cheekSquintLeft", 0.2f);
    Set(&s, "mouthFunnel", 0.4f);
    Set(&s, "browInnerUp", 0.3f);
    Set(&s, "browOuterUpLeft", 0.2f);
    Set(&s, "mouthRollLower", 0.7f);  // Bound by no preset: drives its target directly.
    // Expression weights by the default table (README, "VRM"):
    //   aa = jawOpen = 0.6; ih = (0.3 + 0.1) / 2 = 0.2; ou = pucker = 0; oh = funnel = 0.4;
    //   ee = mean of upper-up and lower-down = 0; happy = (0.4 + 0.2) / 2 = 0.3;
    //   angry = 0.5 / 2 = 0.25; sad = 0.5 x browInnerUp = 0.15; relaxed = 0.2 / 2 = 0.1;
    //   surprised = 0.2 / 2 = 0.1.
    std::vector<float> e(static_cast<std::size_t>(map.expression_count()));
    map.ApplyExpressions(s, e);
    auto weight_of = [&](std::string_view name) {
      const int i = asset.vrm.FindExpression(name);
      EXPECT_GE(i, 0) << name;
      return i >= 0 ? e[static_cast<std::size_t>(i)] : -1.0f;
    };
    const std::pair<const char*, float> expected_expressions[] = {
        {"aa", 0.6f},      {"ih", 0.2f},        {"ou", 0.0f},     {"oh", 0.4f},
        {"ee", 0.0f},      {"happy", 0.3f},     {"angry", 0.25f}, {"sad", 0.15f},
        {"relaxed", 0.1f}, {"surprised", 0.1f}, {"neutral", 0.0f}};
    for (const auto& [name, want] : expected_expressions)
      EXPECT_NEAR(weight_of(name), want, 1e-6f) << "VRM " << version << ": " << name;
    // Morph weights through the generator's binds (vrm_export.cc, kPresetBinds):
    //   jawOpen = aa + 0.2 ih + 0.1 ou + 0.3 oh + 0.3 surprised = 0.6 + 0.04 + 0 + 0.12 + 0.03
    //   mouthSmileL/R = happy + 0.4 relaxed = 0.34; cheekSquintL = 0.5 happy + 0.3 relaxed = 0.18
    //   mouthStretchL = ih + 0.3 ee = 0.2; browDownL = angry = 0.25
    //   mouthFrownL = 0.3 angry + sad = 0.225; browInnerUp = 0.8 sad + surprised = 0.22
    //   browOuterUpL = surprised = 0.1; mouthFunnel = oh = 0.4; mouthPucker = ou = 0
    std::vector<float> w(static_cast<std::size_t>(asset.target_count), -1.0f);
    map.Apply(s, w);
    const std::pair<const char*, float> expected_targets[] = {
        {"jawOpen", 0.79f},         {"mouthSmileLeft", 0.34f},   {"mouthSmileRight", 0.34f},
        {"cheekSquintLeft", 0.18f}, {"cheekSquintRight", 0.18f}, {"mouthStretchLeft", 0.2f},
        {"browDownLeft", 0.25f},    {"browDownRight", 0.25f},    {"mouthFrownLeft", 0.225f},
        {"browInnerUp", 0.22f},     {"browOuterUpLeft", 0.1f},   {"mouthFunnel", 0.4f},
        {"mouthPucker", 0.0f},      {"mouthRollLower", 0.7f},    {"mouthClose", 0.0f}};
    for (const auto& [name, want] : expected_targets)
      EXPECT_NEAR(w[static_cast<std::size_t>(Target(asset, name))], want, 1e-5f)
          << "VRM " << version << ": " << name;
    // The report: the presets are driven, neutral is not.
    EXPECT_EQ(map.report().undriven_expressions.size(), 1u);
    EXPECT_NE(map.report().ToString(asset).find("expressions nothing drives (1): neutral"),
              std::string::npos)
        << map.report().ToString(asset);
  }
}

TEST(VrmDriving, PerfectSyncCustomExpressionsFollowTheirChannelsOneToOne) {
  for (int version : {0, 1}) {
    const AvatarAsset asset = GeneratedVrm(version, true);
    const RetargetMap map = RetargetMap::Build(asset, nullptr);
    EXPECT_TRUE(map.report().perfect_sync);
    SourceWeights s{};
    for (int c = 0; c < kChannelCount; ++c) s[static_cast<std::size_t>(c)] = 0.02f * (c + 1);
    std::vector<float> e(static_cast<std::size_t>(map.expression_count()));
    map.ApplyExpressions(s, e);
    std::vector<float> w(static_cast<std::size_t>(asset.target_count));
    map.Apply(s, w);
    for (int c = 0; c < kChannelCount; ++c) {
      const std::string_view name = kChannels[static_cast<std::size_t>(c)].name;
      EXPECT_NEAR(w[static_cast<std::size_t>(Target(asset, name))], 0.02f * (c + 1), 1e-6f)
          << "VRM " << version << ": " << name;
    }
    // The presets are left alone (the custom expressions carry the face).
    for (std::size_t i = 0; i < asset.vrm.expressions.size(); ++i) {
      if (asset.vrm.expressions[i].preset) {
        EXPECT_EQ(e[i], 0.0f) << asset.vrm.expressions[i].name;
      }
    }
  }
}

// The face plane (targets 0 jawOpen, 1 Face.eyeBlink_L, 2 MouthWide) with hand-written VRM 1.0
// expressions.
AvatarAsset PlaneVrm1(const Json& expressions) {
  testing::GltfBuilder b = testing::FacePlane::Build();
  b.doc()["extensionsUsed"] = Json::array({"VRMC_vrm"});
  b.doc()["extensions"]["VRMC_vrm"] = {{"specVersion", "1.0"}, {"expressions", expressions}};
  Result<AvatarAsset> asset = ParseAvatarAsset(b.ToGltf(), "plane.vrm", ".");
  EXPECT_TRUE(asset.ok()) << asset.message();
  return asset.ok() ? std::move(asset).value() : AvatarAsset{};
}

TEST(VrmDriving, IsBinaryAndTheOverridesHoldTheOtherGroupsBack) {
  const AvatarAsset asset = PlaneVrm1(Json::parse(R"({"preset": {
      "aa": {"morphTargetBinds": [{"node": 0, "index": 0, "weight": 1.0}]},
      "blink": {"morphTargetBinds": [{"node": 0, "index": 1, "weight": 1.0}]},
      "happy": {"morphTargetBinds": [{"node": 0, "index": 2, "weight": 1.0}],
                "overrideMouth": "block", "overrideBlink": "blend"},
      "surprised": {"morphTargetBinds": [{"node": 0, "index": 2, "weight": 1.0}], "isBinary": true}
  }})"));
  const RetargetMap map = RetargetMap::Build(asset, nullptr);
  ASSERT_EQ(map.expression_count(), 4);
  SourceWeights s{};
  Set(&s, "jawOpen", 0.8f);
  Set(&s, "eyeBlinkLeft", 1.0f);  // No blinkLeft/Right: blink = mean of both eyes = 1.
  Set(&s, "eyeBlinkRight", 1.0f);
  Set(&s, "browOuterUpLeft", 0.4f);  // surprised = 0.4 -> binary 0.
  Set(&s, "browOuterUpRight", 0.4f);
  std::vector<float> w(static_cast<std::size_t>(asset.target_count));
  // happy off: aa and blink pass.
  map.Apply(s, w);
  EXPECT_NEAR(w[0], 0.8f, 1e-6f);
  EXPECT_NEAR(w[1], 1.0f, 1e-6f);
  EXPECT_NEAR(w[2], 0.0f, 1e-6f);
  // happy 0.4: the mouth is blocked (aa 0), the blink blended to 1 x (1 - 0.4) = 0.6.
  Set(&s, "mouthSmileLeft", 0.4f);
  Set(&s, "mouthSmileRight", 0.4f);
  map.Apply(s, w);
  EXPECT_NEAR(w[0], 0.0f, 1e-6f);
  EXPECT_NEAR(w[1], 0.6f, 1e-6f);
  EXPECT_NEAR(w[2], 0.4f, 1e-6f);
  // surprised 0.6 snaps to 1; happy 0.4 + surprised 1 on one target is clamped to 1.
  Set(&s, "browOuterUpLeft", 0.6f);
  Set(&s, "browOuterUpRight", 0.6f);
  map.Apply(s, w);
  EXPECT_NEAR(w[2], 1.0f, 1e-6f);
  Set(&s, "mouthSmileLeft", 0.0f);
  Set(&s, "mouthSmileRight", 0.0f);
  map.Apply(s, w);
  EXPECT_NEAR(w[2], 1.0f, 1e-6f) << "surprised alone, binary";
  EXPECT_NEAR(w[0], 0.8f, 1e-6f) << "happy off again: the mouth passes";
}

// expressions.md: blends add up (saturated), an overridden isBinary expression is suppressed by any
// effect, an override of the expression's own group is ignored.
TEST(VrmDriving, OverridesBlendBySumAndSuppressAnOverriddenBinary) {
  const AvatarAsset asset = PlaneVrm1(Json::parse(R"({"preset": {
      "blink": {"morphTargetBinds": [{"node": 0, "index": 1, "weight": 1.0}],
                "overrideBlink": "block"},
      "lookUp": {"morphTargetBinds": [{"node": 0, "index": 0, "weight": 1.0}], "isBinary": true},
      "happy": {"morphTargetBinds": [{"node": 0, "index": 2, "weight": 1.0}],
                "overrideBlink": "blend", "overrideLookAt": "blend"},
      "relaxed": {"morphTargetBinds": [{"node": 0, "index": 2, "weight": 1.0}],
                  "overrideBlink": "blend"}
  }})"));
  const RetargetMap map = RetargetMap::Build(asset, nullptr);
  SourceWeights s{};
  for (const char* name : {"eyeBlinkLeft", "eyeBlinkRight", "eyeLookUpLeft", "eyeLookUpRight"})
    Set(&s, name, 1.0f);
  std::vector<float> w(static_cast<std::size_t>(asset.target_count));
  map.Apply(s, w);
  EXPECT_NEAR(w[1], 1.0f, 1e-6f) << "blink's own overrideBlink is ignored";
  EXPECT_NEAR(w[0], 1.0f, 1e-6f);
  // happy 0.4 + relaxed 0.3 blend the blink to 1 - 0.7; the binary lookUp is gone.
  Set(&s, "mouthSmileLeft", 0.4f);
  Set(&s, "mouthSmileRight", 0.4f);
  Set(&s, "cheekSquintLeft", 0.3f);
  Set(&s, "cheekSquintRight", 0.3f);
  map.Apply(s, w);
  EXPECT_NEAR(w[1], 0.3f, 1e-6f);
  EXPECT_NEAR(w[0], 0.0f, 1e-6f);
  EXPECT_NEAR(w[2], 0.7f, 1e-6f);
  // 0.7 + 0.6 saturates: no blink at all.
  Set(&s, "mouthSmileLeft", 0.7f);
  Set(&s, "mouthSmileRight", 0.7f);
  Set(&s, "cheekSquintLeft", 0.6f);
  Set(&s, "cheekSquintRight", 0.6f);
  map.Apply(s, w);
  EXPECT_NEAR(w[1], 0.0f, 1e-6f);
  EXPECT_NEAR(w[2], 1.0f, 1e-6f) << "0.7 + 0.6 on one target, clamped";
}

TEST(VrmDriving, TheMappingFileOverridesExpressionsInEitherVersionsSpelling) {
  const AvatarAsset asset = GeneratedVrm(1, false);
  Result<MappingSpec> spec = ParseMappingSpec(R"({
      "auto": true,
      "expressions": {
        "A": {"from": {"mouthFunnel": 1.0}, "gain": 0.5},
        "Joy": {"from": {"cheekPuff": 1.0}},
        "wink": {"from": {"jawOpen": 1.0}}
      }})",
                                              "map.json");
  ASSERT_TRUE(spec.ok()) << spec.message();
  const RetargetMap map = RetargetMap::Build(asset, &*spec);
  SourceWeights s{};
  Set(&s, "jawOpen", 0.9f);
  Set(&s, "mouthFunnel", 0.6f);
  Set(&s, "cheekPuff", 0.7f);
  Set(&s, "mouthSmileLeft", 1.0f);
  std::vector<float> e(static_cast<std::size_t>(map.expression_count()));
  map.ApplyExpressions(s, e);
  EXPECT_NEAR(e[static_cast<std::size_t>(asset.vrm.FindExpression("aa"))], 0.3f, 1e-6f);
  EXPECT_NEAR(e[static_cast<std::size_t>(asset.vrm.FindExpression("happy"))], 0.7f, 1e-6f);
  // oh keeps its default (funnel).
  EXPECT_NEAR(e[static_cast<std::size_t>(asset.vrm.FindExpression("oh"))], 0.6f, 1e-6f);
  ASSERT_EQ(map.report().unmatched_expression_entries, std::vector<std::string>{"wink"});
  EXPECT_NE(map.report().ToString(asset).find("mapping expressions this avatar lacks: wink"),
            std::string::npos);
  // "auto": false: only what the file names.
  Result<MappingSpec> only =
      ParseMappingSpec(R"({"auto": false, "expressions": {"aa": {"from": {"jawOpen": 1}}}})", "m");
  ASSERT_TRUE(only.ok());
  const RetargetMap only_map = RetargetMap::Build(asset, &*only);
  only_map.ApplyExpressions(s, e);
  for (std::size_t i = 0; i < e.size(); ++i) {
    EXPECT_NEAR(e[i], asset.vrm.expressions[i].name == "aa" ? 0.9f : 0.0f, 1e-6f)
        << asset.vrm.expressions[i].name;
  }
  // Errors name the expression and the field.
  Result<MappingSpec> bad =
      ParseMappingSpec(R"({"expressions": {"aa": {"from": {"jawOpn": 1}}}})", "map.json");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("map.json: expression 'aa': 'from': 'jawOpn' is not a channel"),
            std::string::npos)
      << bad.message();
}

// The README's "expressions" example is a valid map, and both of its keys name presets of our VRM.
TEST(VrmDriving, TheReadmesExpressionExampleParsesAndMatches) {
  const char* dir = std::getenv("FACECAST_SOURCE_DIR");
  Result<std::string> readme =
      ReadFile(std::filesystem::path(dir ? dir : ".") / "client/viewer/README.md");
  ASSERT_TRUE(readme.ok()) << readme.message();
  const auto at = readme->find("**The mapping file** overrides or adds expression rules");
  ASSERT_NE(at, std::string::npos);
  const auto begin = readme->find("```json\n", at);
  const auto end = readme->find("```", begin + 8);
  ASSERT_TRUE(begin != std::string::npos && end != std::string::npos);
  Result<MappingSpec> spec = ParseMappingSpec(readme->substr(begin + 8, end - begin - 8), "README");
  ASSERT_TRUE(spec.ok()) << spec.message();
  ASSERT_EQ(spec->expressions.size(), 2u);
  const AvatarAsset asset = GeneratedVrm(0, false);
  const RetargetMap map = RetargetMap::Build(asset, &*spec);
  EXPECT_TRUE(map.report().unmatched_expression_entries.empty());
}

// The humanoid finds what names cannot: a body whose bones are "BoneHead", "BoneNeck" (no name
// rule matches) is rigged through VRMC_vrm.humanoid, and the head pose then turns the head vertices
// by the pose and leaves the body's where they were.
TEST(VrmDriving, TheHumanoidsHeadAndNeckTurnTheHeadWhereNamesFindNothing) {
  testing::GltfBuilder b = testing::RiggedBody::Build("Bone");
  Result<AvatarAsset> by_name = ParseAvatarAsset(b.ToGlb(), "bones.glb", ".");
  ASSERT_TRUE(by_name.ok()) << by_name.message();
  EXPECT_EQ(by_name->head_joint, -1) << "no name rule matches BoneHead";
  // RiggedBody's nodes: 0 head, 1 neck, 2 spine, 3 hips, 4 the mesh.
  b.doc()["extensionsUsed"] = Json::array({"VRMC_vrm"});
  b.doc()["extensions"]["VRMC_vrm"] = Json::parse(R"({"specVersion": "1.0", "humanoid":
      {"humanBones": {"head": {"node": 0}, "neck": {"node": 1}, "spine": {"node": 2},
                      "hips": {"node": 3}}}})");
  Result<AvatarAsset> asset = ParseAvatarAsset(b.ToGlb(), "bones.vrm", ".");
  ASSERT_TRUE(asset.ok()) << asset.message();
  EXPECT_EQ(asset->head_joint, 0);
  EXPECT_EQ(asset->neck_joint, 1);
  AvatarState state(*asset);
  ASSERT_TRUE(state.rigged());
  const glm::quat yaw = glm::angleAxis(glm::radians(40.0f), glm::vec3(0, 1, 0));
  state.SetHeadRotation(yaw);
  state.Update(glm::mat4(1.0f));
  const Primitive& p = asset->meshes[0].primitives[0];
  std::vector<glm::vec3> pos(p.vertex_count()), nrm(p.vertex_count());
  MorphCpu(p, {}, pos, nrm);
  SkinCpu(p, state.JointMatrices(0), pos, nrm);
  const std::vector<glm::vec3> bind = testing::RiggedBody::Positions();
  for (std::size_t v = 0; v < bind.size(); ++v) {
    // Both pivots lie on the y axis: the head ends turned by the whole yaw about it.
    const glm::vec3 want = testing::RiggedBody::IsHead(v) ? yaw * bind[v] : bind[v];
    EXPECT_NEAR(glm::length(pos[v] - want), 0.0f, 1e-5f) << "vertex " << v;
  }
}

// Bone look-at: the eye bones turn by the eye sources, each eyeLook weight of 1 a range's full
// turn, towards the avatar's left and up in both versions' frames (1.0 faces +z, 0.x -z in its
// own).
TEST(VrmDriving, EyeBonesFollowTheEyeSourcesWithinTheLookAtRanges) {
  for (int version : {0, 1}) {
    testing::GltfBuilder b = testing::FacePlane::Build();
    const char* ext = version == 1 ? "VRMC_vrm" : "VRM";
    b.doc()["extensionsUsed"] = Json::array({ext});
    // Node 0 ("face") stands in for the left eye, under node 1 ("head").
    b.doc()["extensions"][ext] =
        version == 1 ? Json::parse(R"({"specVersion": "1.0",
            "humanoid": {"humanBones": {"head": {"node": 1}, "leftEye": {"node": 0}}},
            "lookAt": {"type": "bone",
                       "rangeMapHorizontalOuter": {"inputMaxValue": 90, "outputScale": 20},
                       "rangeMapVerticalUp": {"inputMaxValue": 90, "outputScale": 15}}})")
                     : Json::parse(R"({"humanoid": {"humanBones": [{"bone": "head", "node": 1},
                                                                   {"bone": "leftEye", "node": 0}]},
            "firstPerson": {"lookAtTypeName": "Bone",
                            "lookAtHorizontalOuter": {"xRange": 90, "yRange": 20},
                            "lookAtVerticalUp": {"xRange": 90, "yRange": 15}}})");
    Result<AvatarAsset> asset = ParseAvatarAsset(b.ToGltf(), "eyes.vrm", ".");
    ASSERT_TRUE(asset.ok()) << asset.message();
    ASSERT_EQ(asset->vrm.left_eye, 0);
    ASSERT_TRUE(asset->vrm.look_at.bones);
    SourceWeights s{};
    Set(&s, "eyeLookOutLeft", 0.5f);  // 10 degrees to the left.
    Set(&s, "eyeLookUpLeft", 1.0f);   // 15 degrees up.
    glm::quat left, right;
    VrmEyeRotations(*asset, s, &left, &right);
    EXPECT_NEAR(glm::angle(right), 0.0f, 1e-6f) << "no right eye";
    const glm::vec3 forward(0.0f, 0.0f, version == 1 ? 1.0f : -1.0f);
    const glm::vec3 gaze = left * forward;
    const float to_left = version == 1 ? gaze.x : -gaze.x;  // The avatar's left: +x, or -x in 0.x.
    EXPECT_NEAR(std::atan2(to_left, std::abs(gaze.z)), glm::radians(10.0f), 1e-4f) << version;
    EXPECT_NEAR(std::asin(gaze.y), glm::radians(15.0f), 1e-4f) << version;
    // The state turns the eye node in its own frame.
    AvatarState state(*asset);
    state.SetEyeRotations(left, right);
    state.Update(glm::mat4(1.0f));
    const glm::mat4 want =
        state.NodeWorld(1) * asset->nodes[0].LocalMatrix() * glm::mat4_cast(left);
    for (int c = 0; c < 4; ++c)
      EXPECT_NEAR(glm::length(state.NodeWorld(0)[c] - want[c]), 0.0f, 1e-5f);
    // Expression look-at leaves the bones alone.
    asset->vrm.look_at.bones = false;
    VrmEyeRotations(*asset, s, &left, &right);
    EXPECT_NEAR(glm::angle(left), 0.0f, 1e-6f);
  }
}

TEST(VrmDriving, ApplyAllocatesNothing) {
  const AvatarAsset asset = GeneratedVrm(1, true);
  const RetargetMap map = RetargetMap::Build(asset, nullptr);
  SourceWeights s{};
  std::vector<float> w(static_cast<std::size_t>(asset.target_count));
  std::vector<float> e(static_cast<std::size_t>(map.expression_count()));
  const long before = facecast::testing::AllocationCount();
  for (int frame = 0; frame < 200; ++frame) {
    s[static_cast<std::size_t>(frame % kChannelCount)] = 0.005f * static_cast<float>(frame);
    map.Apply(s, w);
    map.ApplyExpressions(s, e);
    glm::quat left, right;
    VrmEyeRotations(asset, s, &left, &right);
  }
  EXPECT_EQ(facecast::testing::AllocationCount() - before, 0);
}

}  // namespace
}  // namespace facecast::viewer
