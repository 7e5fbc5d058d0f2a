// Fuzz target: the glTF/GLB loader (ParseAvatarAsset) on hostile bytes. Whatever the input, it
// returns an avatar or an error; it never crashes, hangs or reads out of bounds (the sanitizer
// build and the libFuzzer run check the latter). Seeds reach the GLB header, the JSON, accessors,
// skins, a data-URI image, and the meshopt and Draco decoders (compressed copies of a triangle).
#include <cstdint>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "compressed_copies.h"
#include "facecast/shared/log.h"
#include "facecast/viewer/avatar_asset.h"
#include "test_gltf.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool quiet = [] {
    facecast::SetLogLevel(facecast::LogLevel::kOff);
    return true;
  }();
  (void)quiet;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  facecast::Result<facecast::viewer::AvatarAsset> asset =
      facecast::viewer::ParseAvatarAsset(bytes, "fuzz.glb", "/nonexistent-fuzz-dir");
  if (asset.ok()) {
    // A loaded avatar is consistent: every index in range, every target sized like its primitive.
    for (const auto& mesh : asset->meshes) {
      for (const auto& p : mesh.primitives) {
        for (std::uint32_t i : p.indices) {
          if (i >= p.vertex_count()) __builtin_trap();
        }
        for (const auto& d : p.position_deltas) {
          if (d.size() != p.vertex_count()) __builtin_trap();
        }
      }
    }
  } else if (asset.message().find("fuzz.glb") == std::string::npos) {
    __builtin_trap();  // Every error names the file.
  }
  return 0;
}

// Small seeds (the replay mutates every byte of each): a textured triangle with one morph target
// under a parent node, as .glb and as .gltf, a skinned one, and VRM 0.x and 1.0 versions (Vrm
// below).
facecast::viewer::testing::GltfBuilder Triangle(bool textured, bool skinned) {
  facecast::viewer::testing::GltfBuilder b;
  nlohmann::json attributes = {{"POSITION", b.AddVec3({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}})},
                               {"NORMAL", b.AddVec3({{0, 0, 1}, {0, 0, 1}, {0, 0, 1}})}};
  nlohmann::json material = {{"pbrMetallicRoughness", {{"baseColorFactor", {1.0, 0.5, 0.5, 1.0}}}}};
  if (textured) {
    cv::Mat image(2, 2, CV_8UC3, cv::Scalar(0, 128, 255));
    std::vector<std::uint8_t> png;
    cv::imencode(".png", image, png);
    attributes["TEXCOORD_0"] = b.AddFloats({0, 0, 1, 0, 0, 1}, 2);
    material["pbrMetallicRoughness"]["baseColorTexture"] = {
        {"index", b.AddPngTexture(std::string(png.begin(), png.end()))}};
  }
  if (skinned) {
    attributes["JOINTS_0"] = b.AddJoints({0, 1, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0});
    attributes["WEIGHTS_0"] = b.AddFloats({1, 0, 0, 0, 0.5f, 0.5f, 0, 0, 1, 0, 0, 0}, 4);
  }
  const int m = b.AddMaterial(material);
  const int mesh = b.AddMesh(
      {{"name", "tri"},
       {"primitives",
        {{{"attributes", attributes},
          {"indices", b.AddIndices({0, 1, 2})},
          {"material", m},
          {"targets", {{{"POSITION", b.AddVec3({{0, 0, 0}, {0, -0.5f, 0}, {0, 0, 0}})}}}}}}},
       {"extras", {{"targetNames", {"jawOpen"}}}}});
  const int child = b.AddNode({{"name", "face"}, {"mesh", mesh}}, false);
  b.AddNode({{"name", "head"}, {"translation", {0.0, 0.5, 0.0}}, {"children", {child}}}, true);
  if (skinned) {
    b.doc()["nodes"][0]["skin"] = 0;
    const int j1 = b.AddNode({{"name", "j1"}, {"translation", {0.0, 0.5, 0.0}}}, false);
    const int j0 = b.AddNode({{"name", "j0"}, {"children", {j1}}}, true);
    b.doc()["skins"] = {{{"joints", {j0, j1}}}};
  }
  return b;
}

// The triangle as VRM 1.0 or 0.x (an expression, a perfect-sync one, the humanoid's head), as text
// so that the mutations reach the VRM JSON.
std::string Vrm(int version) {
  facecast::viewer::testing::GltfBuilder b = Triangle(false, false);
  b.doc()["extensionsUsed"] = nlohmann::json::array({version == 1 ? "VRMC_vrm" : "VRM"});
  if (version == 1) {
    b.doc()["extensions"]["VRMC_vrm"] = nlohmann::json::parse(R"({"specVersion": "1.0",
        "humanoid": {"humanBones": {"head": {"node": 1}}},
        "expressions": {"preset": {"aa": {"morphTargetBinds": [{"node": 0, "index": 0,
            "weight": 1}], "isBinary": false, "overrideBlink": "block"}},
          "custom": {"jawOpen": {"morphTargetBinds": [{"node": 0, "index": 0}]}}}})");
    b.doc()["materials"][0]["extensions"]["VRMC_materials_mtoon"] = {{"specVersion", "1.0"}};
  } else {
    b.doc()["extensions"]["VRM"] = nlohmann::json::parse(R"({"specVersion": "0.0",
        "humanoid": {"humanBones": [{"bone": "head", "node": 1}]},
        "blendShapeMaster": {"blendShapeGroups": [{"name": "A", "presetName": "a",
            "binds": [{"mesh": 0, "index": 0, "weight": 100}], "isBinary": false}]},
        "materialProperties": [{"shader": "VRM/MToon"}]})");
  }
  return b.ToGltf();
}

std::vector<std::vector<std::uint8_t>> FuzzSeeds() {
  std::vector<std::vector<std::uint8_t>> seeds;
  const std::string plain = Triangle(false, false).ToGlb();
  for (const std::string& bytes :
       {plain, Triangle(true, false).ToGltf(), Triangle(false, true).ToGlb(),
        facecast::gltf::testing::MeshoptCopy(plain), facecast::gltf::testing::DracoCopy(plain),
        Vrm(0), Vrm(1)}) {
    seeds.emplace_back(bytes.begin(), bytes.end());
  }
  return seeds;
}
