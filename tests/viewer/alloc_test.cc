// The CPU side of the per-frame render path allocates nothing: CSV sampling, procedural eyes,
// retargeting, the pose update (node and joint matrices), target selection, CPU morphing and label
// triangles, run for many frames under a counting global operator new.
#include <gtest/gtest.h>

#include "counting_allocator.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/coeff_playback.h"
#include "facecast/viewer/label_text.h"
#include "facecast/viewer/procedural_eyes.h"
#include "facecast/viewer/retarget.h"
#include "facecast/viewer/scene_layout.h"
#include "test_gltf.h"

namespace facecast::viewer {
namespace {

// Builds an avatar with a skin as well as morph targets: the face plane, skinned to two joints.
AvatarAsset SkinnedPlane() {
  testing::GltfBuilder b = testing::FacePlane::Build();
  std::vector<std::uint16_t> joints;
  std::vector<float> weights;
  for (const glm::vec3& p : testing::FacePlane::Positions()) {
    joints.insert(joints.end(), {0, 1, 0, 0});
    const float w = p.y + 0.5f;
    weights.insert(weights.end(), {1.0f - w, w, 0.0f, 0.0f});
  }
  auto& attributes = b.doc()["meshes"][0]["primitives"][0]["attributes"];
  attributes["JOINTS_0"] = b.AddJoints(joints);
  attributes["WEIGHTS_0"] = b.AddFloats(weights, 4);
  const int j1 = b.AddNode({{"name", "j1"},
                            {"translation", {0.0, 0.5, 0.0}},
                            {"rotation", {0.0, 0.0, 0.3826834, 0.9238795}}},
                           false);
  const int j0 = b.AddNode({{"name", "j0"}, {"children", {j1}}}, true);
  b.doc()["skins"] = {{{"name", "rig"}, {"joints", {j0, j1}}}};
  b.doc()["nodes"][0]["skin"] = 0;
  Result<AvatarAsset> asset = LoadAvatarAsset(testing::WriteTemp("skinned.gltf", b.ToGltf()));
  EXPECT_TRUE(asset.ok()) << asset.message();
  return std::move(asset).value();
}

TEST(PerFrameUpdate, AllocatesNothing) {
  const AvatarAsset asset = SkinnedPlane();
  ASSERT_EQ(asset.skins.size(), 1u);
  Result<CoeffPlayback> playback =
      CoeffPlayback::Parse("t,x.jawOpen,x.mouthStretchLeft\n0,0,0\n0.5,1,0.5\n1,0,1\n", "c.csv");
  ASSERT_TRUE(playback.ok()) << playback.message();
  Result<MappingSpec> spec = ParseMappingSpec(
      R"({"targets": {"MouthWide": {"from": {"mouthStretchLeft": 1, "jawOpen": 0.5}, "curve": {"points": [[0,0],[1,1]]}}}})",
      "m.json");
  ASSERT_TRUE(spec.ok()) << spec.message();
  const RetargetMap map = RetargetMap::Build(asset, &*spec);
  AvatarState state(asset);
  ProceduralEyes eyes(ProceduralEyesOptions{});
  LabelBuilder labels;
  std::vector<LabelVertex> label_vertices(8192);
  const Primitive& primitive = asset.meshes[0].primitives[0];
  std::vector<glm::vec3> positions(primitive.vertex_count()), normals(primitive.vertex_count());
  std::vector<int> scratch(static_cast<std::size_t>(asset.target_count)), indices(128);
  std::vector<float> active(128);
  ChannelWeights channels{};
  SourceWeights sources{};
  OrbitCamera camera;
  camera.Frame(2, 1.5f);

  float checksum = 0.0f;
  const long before = facecast::testing::AllocationCount();
  for (int frame = 0; frame < 500; ++frame) {
    const double t = frame / 60.0;
    playback->Sample(t, true, &channels);
    std::copy(channels.begin(), channels.end(), sources.begin());
    eyes.Update(1.0 / 60.0, &sources);
    map.Apply(sources, state.target_weights());
    HeadPose pose;
    pose.rotation_wxyz = {0.99f, 0.1f, 0.0f, 0.0f};
    const glm::mat4 head =
        HeadPoseTransform(pose, HeadPose{}, AssetCentre(asset), AssetUnitsPerMetre(asset));
    state.Update(SlotPlacement(asset, frame % 2, 2, head));
    const int count = SelectActiveTargets(state.target_weights(), 1e-5f, scratch, indices, active);
    MorphCpu(primitive, state.target_weights(), positions, normals);
    SkinCpu(primitive, state.JointMatrices(0), positions, normals);
    const int vertices = labels.Build("participant 7", 10.0f, 10.0f, 2.0f, label_vertices, 6);
    const glm::mat4 vp = camera.Projection(1.5f) * camera.View();
    checksum += static_cast<float>(count + vertices) + positions[0].x + vp[0][0];
  }
  EXPECT_EQ(facecast::testing::AllocationCount() - before, 0) << "the per-frame path allocated";
  EXPECT_TRUE(std::isfinite(checksum));
  // The counter itself works (else the assertion above proves nothing).
  const long probe_before = facecast::testing::AllocationCount();
  std::vector<int>* probe = new std::vector<int>(10);
  const long probe_after = facecast::testing::AllocationCount();
  delete probe;
  EXPECT_GE(probe_after - probe_before, 1);
}

}  // namespace
}  // namespace facecast::viewer
