// VRM 1.0 (VRMC_vrm) and 0.x (VRM) read by facecast::gltf: hand-written minimal files for the edge
// cases (binds that point nowhere, weights out of range, unknown presets, expressions that bind
// nothing: warnings naming the field; fields of the wrong type: errors naming it), and the VRM
// files our own generator writes (capture/face's ConvertGlbToVrm on the committed avatar) checked
// field by field against what it wrote, read here independently with a JSON parser.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <glm/gtc/quaternion.hpp>
#include <opencv2/imgcodecs.hpp>

#include "facecast/capture/face/vrm_export.h"
#include "facecast/gltf/avatar_asset.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/files.h"
#include "test_gltf.h"

namespace facecast::gltf {
namespace {

using Json = nlohmann::json;
using viewer::testing::FacePlane;

// The face plane (node 0 "face" with mesh 0 "Face", targets jawOpen, Face.eyeBlink_L, MouthWide;
// node 1 "head" its parent) with a VRM extension.
Result<AvatarAsset> PlaneWith(const std::string& extension, const Json& value,
                              const Json& extra_materials = Json()) {
  viewer::testing::GltfBuilder b = FacePlane::Build();
  b.doc()["extensionsUsed"] = Json::array({extension});
  b.doc()["extensions"][extension] = value;
  if (!extra_materials.is_null()) b.doc()["materials"][0]["extensions"] = extra_materials;
  return ParseAvatarAsset(b.ToGltf(), "plane.vrm", ".");
}

bool Warned(const AvatarAsset& asset, const std::string& field, const std::string& words) {
  for (const std::string& w : asset.warnings) {
    if (w.find(field) != std::string::npos && w.find(words) != std::string::npos) return true;
  }
  return false;
}

std::string AllWarnings(const AvatarAsset& asset) {
  std::string s;
  for (const std::string& w : asset.warnings) s += w + "\n";
  return s;
}

TEST(VrmTest, Vrm1ExpressionsAndHumanoidWithTheEdgeCasesWarnedByField) {
  const Json vrm = Json::parse(R"({
    "specVersion": "1.0",
    "humanoid": {"humanBones": {"head": {"node": 1}, "hips": {"node": 9}}},
    "expressions": {
      "preset": {
        "aa": {"morphTargetBinds": [{"node": 0, "index": 0, "weight": 0.8}], "isBinary": true,
               "overrideBlink": "block", "overrideMouth": "none", "overrideLookAt": "blend"},
        "blink": {"morphTargetBinds": [{"node": 0, "index": 1, "weight": 1.5}]},
        "ih": {},
        "ou": {"morphTargetBinds": [{"node": 0, "index": 7, "weight": 1}]},
        "oh": {"morphTargetBinds": [{"node": 1, "index": 0, "weight": 1}]},
        "Happy": {"morphTargetBinds": [{"node": 0, "index": 2, "weight": 0.25}]},
        "neutral": {}
      },
      "custom": {"jawOpen": {"morphTargetBinds": [{"node": 0, "index": 0}]}}
    }})");
  Result<AvatarAsset> loaded =
      PlaneWith("VRMC_vrm", vrm, {{"VRMC_materials_mtoon", Json::object()}});
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  const AvatarAsset& a = *loaded;
  ASSERT_EQ(a.vrm.version, VrmVersion::kVrm1);
  // nlohmann keeps object keys sorted: Happy aa blink ih neutral oh ou, then the custom one.
  ASSERT_EQ(a.vrm.expressions.size(), 8u) << AllWarnings(a);
  const VrmExpression& aa = a.vrm.expressions[static_cast<std::size_t>(a.vrm.FindExpression("aa"))];
  EXPECT_TRUE(aa.preset);
  ASSERT_EQ(aa.binds.size(), 1u);
  EXPECT_EQ(aa.binds[0].mesh, 0);
  EXPECT_EQ(aa.binds[0].target, 0);
  EXPECT_FLOAT_EQ(aa.binds[0].weight, 0.8f);
  EXPECT_TRUE(aa.is_binary);
  EXPECT_EQ(aa.override_blink, VrmOverride::kBlock);
  EXPECT_EQ(aa.override_mouth, VrmOverride::kNone);
  EXPECT_EQ(aa.override_look_at, VrmOverride::kBlend);
  // Out of range: clamped, with the field named.
  const VrmExpression& blink =
      a.vrm.expressions[static_cast<std::size_t>(a.vrm.FindExpression("blink"))];
  ASSERT_EQ(blink.binds.size(), 1u);
  EXPECT_FLOAT_EQ(blink.binds[0].weight, 1.0f);
  EXPECT_TRUE(Warned(a, "VRMC_vrm.expressions.preset.blink.morphTargetBinds[0].weight",
                     "outside 0-1: clamped"))
      << AllWarnings(a);
  // Binds that point nowhere are dropped, named.
  EXPECT_TRUE(
      a.vrm.expressions[static_cast<std::size_t>(a.vrm.FindExpression("ou"))].binds.empty());
  EXPECT_TRUE(Warned(a, "VRMC_vrm.expressions.preset.ou.morphTargetBinds[0].index",
                     "has 3 morph targets, not 8"))
      << AllWarnings(a);
  EXPECT_TRUE(Warned(a, "VRMC_vrm.expressions.preset.oh.morphTargetBinds[0].node", "has no mesh"));
  // An unknown preset is read as a custom expression.
  const int happy = a.vrm.FindExpression("Happy");
  ASSERT_GE(happy, 0);
  EXPECT_FALSE(a.vrm.expressions[static_cast<std::size_t>(happy)].preset);
  EXPECT_TRUE(Warned(a, "VRMC_vrm.expressions.preset.Happy", "not a VRM 1.0 preset"));
  // Expressions that bind nothing: one line naming them (neutral is expected to be empty).
  EXPECT_TRUE(Warned(a, "VRMC_vrm.expressions", "move nothing: ih, oh, ou")) << AllWarnings(a);
  EXPECT_FALSE(Warned(a, "move nothing", "neutral"));
  // The custom one, weight defaulting to 1.
  const int jaw = a.vrm.FindExpression("jawOpen");
  ASSERT_GE(jaw, 0);
  EXPECT_FALSE(a.vrm.expressions[static_cast<std::size_t>(jaw)].preset);
  EXPECT_FLOAT_EQ(a.vrm.expressions[static_cast<std::size_t>(jaw)].binds.at(0).weight, 1.0f);
  // Humanoid: head is node 1 and drives the head pose; the hips point nowhere.
  EXPECT_EQ(a.vrm.head, 1);
  EXPECT_EQ(a.head_joint, 1);
  EXPECT_EQ(a.neck_joint, -1);
  EXPECT_TRUE(Warned(a, "VRMC_vrm.humanoid.humanBones.hips.node", "node 9 does not exist"));
  // MToon: drawn lit, reported.
  EXPECT_EQ(a.vrm.mtoon_materials, 1);
  EXPECT_FALSE(a.materials[0].unlit);
  ASSERT_EQ(a.extensions.size(), 1u);
  EXPECT_EQ(a.extensions[0].use, ExtensionUse::kUsed);
  EXPECT_NE(a.extensions[0].note.find("VRM 1.0: 8 expressions (6 preset, 2 custom)"),
            std::string::npos)
      << a.extensions[0].note;
}

TEST(VrmTest, Vrm1FieldsOfTheWrongTypeAreErrorsNamingThem) {
  struct Case {
    const char* json;
    const char* field;
  };
  const Case cases[] = {
      {R"({"expressions": {"preset": {"aa": {"morphTargetBinds": "jaw"}}}})",
       "plane.vrm: VRMC_vrm.expressions.preset.aa.morphTargetBinds: expected an array"},
      {R"({"expressions": {"preset": {"aa": {"morphTargetBinds": [{"node": 0, "index": "x"}]}}}})",
       "VRMC_vrm.expressions.preset.aa.morphTargetBinds[0].index: expected an integer index"},
      {R"({"expressions": {"custom": {"x": {"morphTargetBinds": [{"node": 0, "index": 0,
           "weight": "half"}]}}}})",
       "VRMC_vrm.expressions.custom.x.morphTargetBinds[0].weight: expected a number"},
      {R"({"expressions": {"preset": {"aa": {"overrideBlink": "sometimes"}}}})",
       "VRMC_vrm.expressions.preset.aa.overrideBlink: expected \"none\", \"block\" or \"blend\""},
      {R"({"expressions": {"preset": {"aa": {"isBinary": 1}}}})",
       "VRMC_vrm.expressions.preset.aa.isBinary: expected true or false"},
      {R"({"humanoid": {"humanBones": [{"bone": "head", "node": 1}]}})",
       "VRMC_vrm.humanoid.humanBones: expected an object"},
      {R"({"expressions": []})", "VRMC_vrm.expressions: expected an object"},
  };
  for (const Case& c : cases) {
    Result<AvatarAsset> loaded = PlaneWith("VRMC_vrm", Json::parse(c.json));
    ASSERT_FALSE(loaded.ok()) << c.json;
    EXPECT_NE(loaded.message().find(c.field), std::string::npos)
        << "got: " << loaded.message() << "\nwanted: " << c.field;
  }
}

TEST(VrmTest, Vrm0GroupsBecomeVrm1TermsAndTheModelIsTurnedToFacePlusZ) {
  const Json vrm = Json::parse(R"({
    "specVersion": "0.0",
    "humanoid": {"humanBones": [{"bone": "head", "node": 1}, {"bone": "neck", "node": 42}]},
    "blendShapeMaster": {"blendShapeGroups": [
      {"name": "A", "presetName": "a", "binds": [{"mesh": 0, "index": 0, "weight": 50}]},
      {"name": "Blink_L", "presetName": "blink_l", "binds": [{"mesh": 0, "index": 1, "weight": 150}],
       "isBinary": true},
      {"name": "Wink", "presetName": "wink", "binds": [{"mesh": 0, "index": 2, "weight": 100}]},
      {"name": "Surprised", "presetName": "unknown", "binds": [{"mesh": 3, "index": 0, "weight": 100}]},
      {"name": "JawOpen", "presetName": "unknown", "binds": [{"mesh": 0, "index": 0, "weight": 100}]},
      {"name": "Joy", "presetName": "joy", "materialValues": [{"materialName": "skin"}]}
    ]},
    "materialProperties": [{"name": "skin", "shader": "VRM/UnlitTexture"}]})");
  Result<AvatarAsset> loaded = PlaneWith("VRM", vrm);
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  const AvatarAsset& a = *loaded;
  ASSERT_EQ(a.vrm.version, VrmVersion::kVrm0);
  std::vector<std::string> names;
  for (const VrmExpression& e : a.vrm.expressions) names.push_back(e.name);
  EXPECT_EQ(names,
            (std::vector<std::string>{"aa", "blinkLeft", "Wink", "surprised", "JawOpen", "happy"}));
  const VrmExpression& aa = a.vrm.expressions[0];
  EXPECT_TRUE(aa.preset);
  ASSERT_EQ(aa.binds.size(), 1u);
  EXPECT_FLOAT_EQ(aa.binds[0].weight, 0.5f);  // 50 of 100.
  EXPECT_FLOAT_EQ(a.vrm.expressions[1].binds.at(0).weight, 1.0f);
  EXPECT_TRUE(a.vrm.expressions[1].is_binary);
  EXPECT_TRUE(Warned(a, "VRM.blendShapeMaster.blendShapeGroups[1] ('Blink_L').binds[0].weight",
                     "outside 0-100: clamped"))
      << AllWarnings(a);
  EXPECT_FALSE(a.vrm.expressions[2].preset);
  EXPECT_TRUE(Warned(a, "VRM.blendShapeMaster.blendShapeGroups[2].presetName",
                     "'wink' is not a VRM 0.x preset"));
  EXPECT_TRUE(a.vrm.expressions[3].preset) << "Surprised, 0.x's custom group, is 1.0's preset";
  EXPECT_TRUE(a.vrm.expressions[3].binds.empty());
  EXPECT_TRUE(Warned(a, "blendShapeGroups[3] ('Surprised').binds[0]", "mesh 3 does not exist"));
  EXPECT_FALSE(a.vrm.expressions[4].preset);
  EXPECT_TRUE(Warned(a, "VRM.blendShapeMaster.blendShapeGroups",
                     "material colour/texture binds are not applied (1 expression(s): happy)"));
  EXPECT_TRUE(Warned(a, "VRM.humanoid.humanBones[1].node", "node 42 does not exist"));
  EXPECT_EQ(a.vrm.head, 1);
  EXPECT_EQ(a.vrm.neck, -1);
  EXPECT_TRUE(a.materials[0].unlit) << "VRM/UnlitTexture";
  EXPECT_EQ(a.vrm.unlit_materials, 1);
  // The half turn about +y on the scene root (node 1, "head").
  const glm::quat r = a.nodes[1].rotation;
  EXPECT_NEAR(std::abs(r.y), 1.0f, 1e-6f);
  EXPECT_NEAR(r.w, 0.0f, 1e-6f);
  // A wrong type is an error naming the field.
  Result<AvatarAsset> bad =
      PlaneWith("VRM", Json::parse(R"({"blendShapeMaster": {"blendShapeGroups": {"A": 1}}})"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("VRM.blendShapeMaster.blendShapeGroups: expected an array"),
            std::string::npos)
      << bad.message();
  bad = PlaneWith("VRM", Json::parse(R"({"blendShapeMaster": {"blendShapeGroups": [
      {"name": "A", "presetName": "a", "binds": [{"mesh": 0, "index": -1}]}]}})"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("blendShapeGroups[0] ('A').binds[0].index: index -1 out of range"),
            std::string::npos)
      << bad.message();
}

// VRM 0.x MToon materials whose core part lost its texture draw _MainTex.
TEST(VrmTest, Vrm0MtoonMainTexIsTheBaseColourTextureWhenTheCoreHasNone) {
  cv::Mat image(2, 2, CV_8UC3, cv::Scalar(0, 128, 255));
  std::vector<std::uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", image, png));
  for (bool vrm : {false, true}) {
    viewer::testing::GltfBuilder b = FacePlane::Build(true, std::string(png.begin(), png.end()));
    b.doc()["materials"][0]["pbrMetallicRoughness"].erase("baseColorTexture");
    if (vrm) {
      b.doc()["extensionsUsed"] = Json::array({"VRM"});
      b.doc()["extensions"]["VRM"] = Json::parse(
          R"({"materialProperties": [{"shader": "VRM/MToon", "textureProperties": {"_MainTex": 0}}]})");
    }
    Result<AvatarAsset> a = ParseAvatarAsset(b.ToGltf(), "tex.vrm", ".");
    ASSERT_TRUE(a.ok()) << a.message();
    EXPECT_EQ(a->materials[0].base_color_image, vrm ? 0 : -1);
    if (vrm) {
      ASSERT_EQ(a->images.at(0).width, 2);
      EXPECT_EQ(a->images[0].rgba[0], 255);  // Red (OpenCV wrote BGR 0, 128, 255).
      EXPECT_FALSE(a->materials[0].unlit);
      EXPECT_EQ(a->vrm.mtoon_materials, 1);
    }
  }
}

// --- The VRM files our generator writes
// -----------------------------------------------------------

std::string Avatar() {
  const char* dir = std::getenv("FACECAST_SOURCE_DIR");
  Result<std::string> bytes =
      ReadFile(std::filesystem::path(dir ? dir : ".") / "assets/face/facecast_face_a.glb");
  EXPECT_TRUE(bytes.ok()) << bytes.message();
  return bytes.ok() ? *bytes : std::string();
}

Json JsonOf(const std::string& glb) {
  std::uint32_t length = 0;
  std::memcpy(&length, glb.data() + 12, 4);
  return Json::parse(glb.substr(20, length));
}

TEST(VrmTest, OurGeneratorsVrmReadsBackAsWritten) {
  const std::string glb = Avatar();
  ASSERT_FALSE(glb.empty());
  const Json source = JsonOf(glb);
  const auto targets = source["meshes"][0]["extras"]["targetNames"].get<std::vector<std::string>>();
  AvatarAsset versions[2];
  for (int version : {0, 1}) {
    for (bool sync : {false, true}) {
      capture::face::VrmExportOptions options;
      options.version = version;
      options.perfect_sync = sync;
      Result<std::string> vrm = capture::face::ConvertGlbToVrm(glb, options);
      ASSERT_TRUE(vrm.ok()) << vrm.message();
      const std::string label = "VRM " + std::to_string(version) + (sync ? " sync" : "");
      Result<AvatarAsset> loaded = ParseAvatarAsset(*vrm, label, ".");
      ASSERT_TRUE(loaded.ok()) << loaded.message();
      const AvatarAsset& a = *loaded;
      EXPECT_TRUE(a.warnings.empty()) << label << ": " << AllWarnings(a);
      ASSERT_EQ(a.vrm.version, version == 0 ? VrmVersion::kVrm0 : VrmVersion::kVrm1);
      const Json written = JsonOf(*vrm);
      // Every preset of the exporter's table that binds a target the avatar has, and neutral.
      std::size_t presets = 0;
      for (const capture::face::VrmPresetBind& p : capture::face::VrmPresetBinds()) {
        std::vector<std::pair<int, float>> want;
        for (std::size_t k = 0; k < p.targets.size() && !p.targets[k].empty(); ++k) {
          const auto it = std::find(targets.begin(), targets.end(), p.targets[k]);
          if (it != targets.end())
            want.emplace_back(static_cast<int>(it - targets.begin()), p.weights[k]);
        }
        const int e = a.vrm.FindExpression(p.preset);
        if (want.empty()) {
          EXPECT_LT(e, 0) << label << ": " << p.preset << " binds nothing and is not written";
          continue;
        }
        ++presets;
        ASSERT_GE(e, 0) << label << ": " << p.preset;
        const VrmExpression& x = a.vrm.expressions[static_cast<std::size_t>(e)];
        EXPECT_TRUE(x.preset);
        ASSERT_EQ(x.binds.size(), want.size()) << label << ": " << p.preset;
        for (std::size_t k = 0; k < want.size(); ++k) {
          EXPECT_EQ(x.binds[k].mesh, 0);
          EXPECT_EQ(x.binds[k].target, want[k].first);
          EXPECT_NEAR(x.binds[k].weight, want[k].second, 1e-6f) << label << ": " << p.preset;
        }
        const bool emotion = p.preset == "happy" || p.preset == "angry" || p.preset == "sad" ||
                             p.preset == "relaxed" || p.preset == "surprised";
        EXPECT_EQ(x.override_blink,
                  version == 1 && emotion ? VrmOverride::kBlend : VrmOverride::kNone);
      }
      EXPECT_GE(presets, 10u) << "the five visemes and five emotions";
      EXPECT_GE(a.vrm.FindExpression("neutral"), 0);
      // Perfect sync: one custom expression per ARKit-named target, bound to it one to one.
      std::size_t custom = 0;
      for (const VrmExpression& x : a.vrm.expressions) {
        if (x.preset) continue;
        ++custom;
        ASSERT_EQ(x.binds.size(), 1u);
        EXPECT_EQ(
            facecast::CanonicalArkitName(x.name),
            facecast::CanonicalArkitName(targets[static_cast<std::size_t>(x.binds[0].target)]));
        EXPECT_FLOAT_EQ(x.binds[0].weight, 1.0f);
      }
      EXPECT_EQ(custom, sync ? targets.size() : 0u) << label;
      EXPECT_EQ(a.vrm.expressions.size(), presets + 1 + custom);
      // Humanoid: hips -> spine -> chest -> neck -> head, parent by parent; the head and neck are
      // the joints the head pose turns, and skin joints.
      const int hips = a.vrm.FindBone("hips"), spine = a.vrm.FindBone("spine"),
                chest = a.vrm.FindBone("chest"), neck = a.vrm.FindBone("neck"),
                head = a.vrm.FindBone("head");
      ASSERT_TRUE(hips >= 0 && spine >= 0 && chest >= 0 && neck >= 0 && head >= 0) << label;
      EXPECT_EQ(a.nodes[static_cast<std::size_t>(head)].parent, neck);
      EXPECT_EQ(a.nodes[static_cast<std::size_t>(neck)].parent, chest);
      EXPECT_EQ(a.nodes[static_cast<std::size_t>(chest)].parent, spine);
      EXPECT_EQ(a.nodes[static_cast<std::size_t>(spine)].parent, hips);
      EXPECT_EQ(a.head_joint, head);
      EXPECT_EQ(a.neck_joint, neck);
      for (const char* limb : {"leftUpperArm", "rightHand", "leftFoot", "rightUpperLeg"})
        EXPECT_GE(a.vrm.FindBone(limb), 0) << limb;
      ASSERT_EQ(a.skins.size(), 1u);
      EXPECT_NE(std::find(a.skins[0].joints.begin(), a.skins[0].joints.end(), head),
                a.skins[0].joints.end());
      // The bones the file names are the reader's (independent JSON read).
      if (version == 1) {
        EXPECT_EQ(written["extensions"]["VRMC_vrm"]["humanoid"]["humanBones"]["head"]["node"],
                  head);
      } else {
        bool found = false;
        for (const Json& b : written["extensions"]["VRM"]["humanoid"]["humanBones"])
          found = found || (b["bone"] == "head" && b["node"] == head);
        EXPECT_TRUE(found);
      }
      // MToon on every material (the avatar's and the added shirt), reported.
      EXPECT_EQ(a.vrm.mtoon_materials, static_cast<int>(a.materials.size()));
      bool reported = false;
      for (const ExtensionReport& r : a.extensions)
        reported = reported ||
                   (r.name == (version == 1 ? "VRMC_vrm" : "VRM") && r.use == ExtensionUse::kUsed);
      EXPECT_TRUE(reported) << a.LoadReport();
      if (!sync) versions[version] = std::move(loaded).value();
    }
  }
  // The 0.x file faces -z as written; turned by the reader it stands where the 1.0 file does.
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(versions[0].bounds_min[k], versions[1].bounds_min[k], 1e-5f) << k;
    EXPECT_NEAR(versions[0].bounds_max[k], versions[1].bounds_max[k], 1e-5f) << k;
    EXPECT_NEAR(versions[0].face_min[k], versions[1].face_min[k], 1e-5f) << k;
  }
  // The face is in front (+z) of the head joint in both: the nose leads.
  EXPECT_GT(versions[0].face_max.z, 0.1f);
  EXPECT_GT(versions[1].face_max.z, 0.1f);
  // Deterministic.
  capture::face::VrmExportOptions options;
  EXPECT_EQ(*capture::face::ConvertGlbToVrm(glb, options),
            *capture::face::ConvertGlbToVrm(glb, options));
}

// Data we did not make: the real scanned Face Cap heads (ARKit targets named browDown_L ...,
// nested node transforms, eyes and teeth as separate meshes, centimetre-scale units) rig into VRM:
// every preset the head has targets for is bound (including the blinks and looks facecap carries),
// each of its 52 ARKit targets gets its perfect-sync expression, and the humanoid is scaled to it.
TEST(VrmTest, OurExporterRigsTheRealScannedHeads) {
  const char* ref = std::getenv("FACECAST_ASSETS_REF");
  if (!ref || !std::filesystem::exists(std::filesystem::path(ref) / "gltf/facecap"))
    GTEST_SKIP() << "FACECAST_ASSETS_REF (../shared/assets-ref) is absent";
  for (const char* name : {"facecap_plain.glb", "facecap_head_generic_mit.glb"}) {
    Result<std::string> glb = ReadFile(std::filesystem::path(ref) / "gltf/facecap" / name);
    ASSERT_TRUE(glb.ok()) << glb.message();
    Result<AvatarAsset> plain = ParseAvatarAsset(*glb, name, ".");
    ASSERT_TRUE(plain.ok()) << plain.message();
    for (int version : {0, 1}) {
      capture::face::VrmExportOptions options;
      options.version = version;
      options.perfect_sync = true;
      Result<std::string> vrm = capture::face::ConvertGlbToVrm(*glb, options);
      ASSERT_TRUE(vrm.ok()) << name << ": " << vrm.message();
      const std::string label = std::string(name) + " as VRM " + std::to_string(version);
      Result<AvatarAsset> loaded = ParseAvatarAsset(*vrm, label, ".");
      ASSERT_TRUE(loaded.ok()) << loaded.message();
      const AvatarAsset& a = *loaded;
      EXPECT_TRUE(a.warnings.empty()) << label << ": " << AllWarnings(a);
      for (const char* preset :
           {"aa", "ih", "ou", "ee", "oh", "happy", "angry", "sad", "relaxed", "surprised", "blink",
            "blinkLeft", "blinkRight", "lookUp", "lookDown", "lookLeft", "lookRight"})
        EXPECT_GE(a.vrm.FindExpression(preset), 0) << label << ": " << preset;
      int custom = 0;
      for (const VrmExpression& e : a.vrm.expressions) custom += e.preset ? 0 : 1;
      EXPECT_EQ(custom, 52) << label;
      ASSERT_GE(a.head_joint, 0);
      ASSERT_GE(a.neck_joint, 0);
      // The head keeps its size and place: its face bounds are the plain file's (turned back for
      // 0.x by the reader), within a part in a thousand of its size.
      const glm::vec3 size = plain->bounds_max - plain->bounds_min;
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(a.face_min[k], plain->bounds_min[k], 1e-3f * size[k] + 1e-5f) << label << k;
        EXPECT_NEAR(a.face_max[k], plain->bounds_max[k], 1e-3f * size[k] + 1e-5f) << label << k;
      }
      // The added shoulders are below the head and about two head widths wide.
      EXPECT_LT(a.bounds_min.y, plain->bounds_min.y - 0.5f * size.y) << label;
      EXPECT_NEAR(a.bounds_max.x - a.bounds_min.x, 2.3f * size.x, 0.4f * size.x) << label;
    }
  }
}

// A plain root face (no transform) is skinned; its child nodes (an eye) and any other root hang
// under the head joint where they were, so they follow the head rigidly.
TEST(VrmTest, TheExportersChildNodesFollowTheHeadWhereTheyWere) {
  viewer::testing::GltfBuilder b = FacePlane::Build();
  Json& doc = b.doc();
  doc["nodes"][1].erase("children");  // The old "head" root, now unused.
  doc["nodes"].push_back({{"name", "eye"}, {"mesh", 0}, {"translation", {0.1, 0.2, 0.05}}});
  doc["nodes"][0]["children"] = Json::array({2});
  doc["scenes"][0]["nodes"] = Json::array({0});
  for (int version : {0, 1}) {
    capture::face::VrmExportOptions options;
    options.version = version;
    Result<std::string> vrm = capture::face::ConvertGlbToVrm(b.ToGlb(), options);
    ASSERT_TRUE(vrm.ok()) << vrm.message();
    Result<AvatarAsset> a = ParseAvatarAsset(*vrm, "child.vrm", ".");
    ASSERT_TRUE(a.ok()) << a.message();
    EXPECT_EQ(a->nodes[0].skin, 0) << "the face is skinned";
    EXPECT_EQ(a->nodes[2].parent, a->head_joint) << "the eye hangs under the head";
    glm::mat4 world(1.0f);
    for (int n = 2; n >= 0; n = a->nodes[static_cast<std::size_t>(n)].parent)
      world = a->nodes[static_cast<std::size_t>(n)].LocalMatrix() * world;
    EXPECT_NEAR(glm::length(glm::vec3(world[3]) - glm::vec3(0.1f, 0.2f, 0.05f)), 0.0f, 1e-5f)
        << "VRM " << version << ": the eye stays where it was (0.x turned back by the reader)";
  }
}

TEST(VrmTest, TheExporterRefusesWhatItCannotRig) {
  capture::face::VrmExportOptions options;
  options.version = 2;
  Result<std::string> r = capture::face::ConvertGlbToVrm(Avatar(), options);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("version must be 0 (VRM 0.x) or 1 (VRM 1.0), got 2"),
            std::string::npos);
  options.version = 1;
  r = capture::face::ConvertGlbToVrm("not a glb", options);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("not a GLB"), std::string::npos);
  // A GLB without a jawOpen target: nothing to find the chin by.
  viewer::testing::GltfBuilder b = FacePlane::Build();
  b.doc()["meshes"][0]["extras"]["targetNames"] = {"a", "b", "c"};
  r = capture::face::ConvertGlbToVrm(b.ToGlb(), options);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("no mesh with a jawOpen morph target"), std::string::npos)
      << r.message();
}

}  // namespace
}  // namespace facecast::gltf
