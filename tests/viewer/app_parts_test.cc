// The viewer application's GPU-free parts: the resolved command line, the scene (who is shown with
// what weights and pose), the view controls, and the roster reconciliation of a live session.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "facecast/shared/channels.h"
#include "facecast/viewer/session_subscription.h"
#include "facecast/viewer/view_controls.h"
#include "facecast/viewer/viewer_scene.h"
#include "facecast/viewer/viewer_settings.h"
#include "test_gltf.h"

namespace facecast::viewer {
namespace {

std::size_t Channel(const char* name) { return static_cast<std::size_t>(*ChannelIndex(name)); }

AvatarKind PlaneKind(const std::string& name) {
  AvatarKind kind;
  kind.path = testing::WriteTemp(name + ".glb", testing::FacePlane::Build().ToGlb()).string();
  Result<AvatarAsset> asset = LoadAvatarAsset(kind.path);
  EXPECT_TRUE(asset.ok()) << asset.message();
  kind.asset = std::make_unique<AvatarAsset>(std::move(asset).value());
  kind.map = std::make_unique<RetargetMap>(RetargetMap::Build(*kind.asset, nullptr));
  return kind;
}

ViewerScene TwoPlanes() {
  std::vector<AvatarKind> kinds;
  kinds.push_back(PlaneKind("scene_a"));
  kinds.push_back(PlaneKind("scene_b"));
  return ViewerScene(std::move(kinds), 1);
}

// --- ResolveViewerSettings

TEST(ViewerSettings, ResolvesFlagsAndNamesWhatIsWrong) {
  ViewerOptions options;
  options.size = "640x360";
  options.sets = {"jawOpen=0.5", "mouthSmile_L=1"};
  options.head = "90,0,0";
  options.screenshot = "out.png";
  Result<ViewerSettings> s = ResolveViewerSettings(options, {"a.glb"}, "/dir");
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(s->width, 640);
  EXPECT_EQ(s->height, 360);
  ASSERT_EQ(s->pins.size(), 2u);
  EXPECT_EQ(s->pins[1].first, static_cast<int>(Channel("mouthSmileLeft")));
  EXPECT_TRUE(s->frames_given);  // A screenshot without --frames is of the first frame.
  EXPECT_EQ(s->options.frames, 1);
  EXPECT_EQ(s->avatar_paths, std::vector<std::string>{"a.glb"});
  // Yaw 90 degrees about +y: w = x... = cos 45, y = sin 45.
  ASSERT_TRUE(s->pinned_head.has_value());
  EXPECT_NEAR(s->pinned_head->rotation_wxyz[0], std::sqrt(0.5f), 1e-6);
  EXPECT_NEAR(s->pinned_head->rotation_wxyz[2], std::sqrt(0.5f), 1e-6);

  struct Case {
    void (*edit)(ViewerOptions*);
    const char* expect;
  };
  for (const Case& c : {
           Case{[](ViewerOptions* o) { o->size = "12by3"; }, "--size: expected WIDTHxHEIGHT"},
           Case{[](ViewerOptions* o) { o->sets = {"jawOpne=1"}; }, "'jawOpne' is not a channel"},
           Case{[](ViewerOptions* o) { o->morph = "fpga"; }, "--morph: expected gpu or cpu"},
           Case{[](ViewerOptions* o) { o->fps = 0; }, "--fps"},
           Case{[](ViewerOptions* o) { o->head = "1,2"; }, "--head: expected 3"},
           Case{[](ViewerOptions* o) { o->camera = "1,x"; }, "--camera: expected 2"},
       }) {
    ViewerOptions bad;
    c.edit(&bad);
    Result<ViewerSettings> r = ResolveViewerSettings(bad, {"a.glb"}, "/dir");
    ASSERT_FALSE(r.ok()) << c.expect;
    EXPECT_NE(r.message().find(c.expect), std::string::npos) << r.message();
  }
  // No --avatar and no default ones: the error names the folder looked in.
  Result<ViewerSettings> none = ResolveViewerSettings(ViewerOptions{}, {}, "/nope");
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.message().find("/nope"), std::string::npos) << none.message();
}

// --- ViewerScene

TEST(ViewerScene, WithoutASessionShowsEveryAvatarLabelledByFileOrLabel) {
  ViewerScene scene = TwoPlanes();
  scene.ShowEveryKind({"alice"});
  ASSERT_EQ(scene.shown().size(), 2u);
  EXPECT_EQ(scene.shown()[0].label, "alice");
  EXPECT_EQ(scene.shown()[1].label, "scene_b");  // No label given: the file's stem.
  EXPECT_EQ(scene.shown()[1].kind, 1);
}

TEST(ViewerScene, FollowsTheRosterKeepingTheStateOfThoseAlreadyShown) {
  ViewerScene scene = TwoPlanes();
  ParticipantRoster roster(2);
  roster.Join(7);
  roster.Join(8);
  EXPECT_TRUE(scene.SyncWithRoster(roster));
  ASSERT_EQ(scene.shown().size(), 2u);
  const AvatarState* state_of_8 = scene.shown()[1].state.get();
  EXPECT_EQ(scene.shown()[1].kind, 1);         // Round-robin over the avatars.
  EXPECT_FALSE(scene.SyncWithRoster(roster));  // Nothing changed.
  roster.Leave(7);
  EXPECT_TRUE(scene.SyncWithRoster(roster));
  ASSERT_EQ(scene.shown().size(), 1u);
  EXPECT_EQ(scene.shown()[0].participant_id, 8u);
  EXPECT_EQ(scene.shown()[0].state.get(), state_of_8);  // The same avatar state moved along.
  roster.Join(9);
  EXPECT_TRUE(scene.SyncWithRoster(roster));
  EXPECT_EQ(scene.shown()[1].kind, 0);  // The third to join gets avatar 3 mod 2.
}

TEST(ViewerScene, ComposesPlayedSessionAndPinnedWeightsInThatOrder) {
  ViewerScene scene = TwoPlanes();
  scene.ShowEveryKind({});
  ChannelWeights played{};
  played[Channel("jawOpen")] = 0.25f;
  SceneInputs inputs;
  inputs.played = &played;
  scene.Compose(inputs);
  // The plane's target 0 is jawOpen.
  EXPECT_FLOAT_EQ(scene.shown()[0].state->target_weights()[0], 0.25f);
  EXPECT_FLOAT_EQ(scene.shown()[1].state->target_weights()[0], 0.25f);
  const std::pair<int, float> pin{static_cast<int>(Channel("jawOpen")), 0.9f};
  inputs.pins = std::span(&pin, 1);
  scene.Compose(inputs);
  EXPECT_FLOAT_EQ(scene.shown()[0].state->target_weights()[0], 0.9f);

  // With a session each avatar shows its own participant's weights, not the played ones.
  ViewerScene live = TwoPlanes();
  ParticipantRoster roster(2);
  roster.Join(7);
  roster.Join(8);
  live.SyncWithRoster(roster);
  Frame frame;
  frame.weights[Channel("jawOpen")] = 0.6f;
  ParticipantRoster::Apply(frame, &roster.entries()[1]);
  SceneInputs session_inputs;
  session_inputs.played = &played;
  session_inputs.roster = &roster;
  live.Compose(session_inputs);
  EXPECT_FLOAT_EQ(live.shown()[0].state->target_weights()[0], 0.0f);
  EXPECT_FLOAT_EQ(live.shown()[1].state->target_weights()[0], 0.6f);
}

TEST(ViewerScene, TheHeadPoseTurnsItsAvatarAndAPinnedPoseWins) {
  ViewerScene scene = TwoPlanes();
  ParticipantRoster roster(2);
  roster.Join(7);
  scene.SyncWithRoster(roster);
  SceneInputs inputs;
  inputs.roster = &roster;
  scene.Compose(inputs);
  const AvatarState& state = *scene.shown()[0].state;
  const glm::vec3 right_before = glm::vec3(state.NodeWorld(0) * glm::vec4(1, 0, 0, 0));
  Frame turned;  // 90 degrees about +y (to the participant's left).
  turned.head.rotation_wxyz = {std::sqrt(0.5f), 0.0f, std::sqrt(0.5f), 0.0f};
  ParticipantRoster::Apply(turned, &roster.entries()[0]);
  scene.Compose(inputs);
  const glm::vec3 right_after = glm::vec3(state.NodeWorld(0) * glm::vec4(1, 0, 0, 0));
  EXPECT_GT(glm::length(right_after - right_before), 0.5f * glm::length(right_before));
  // A pinned head (--head 0,0,0) ignores the frames' pose.
  const std::optional<HeadPose> pinned = HeadPose{};
  inputs.pinned_head = &pinned;
  scene.Compose(inputs);
  const glm::vec3 right_pinned = glm::vec3(state.NodeWorld(0) * glm::vec4(1, 0, 0, 0));
  EXPECT_NEAR(glm::length(right_pinned - right_before), 0.0f, 1e-5f);
}

// A rigged body: the pose's rotation turns the head joint, its position moves the whole body (head
// and hips alike) by the clamped offset: 0.1 m to the participant's right is 0.1 m to the avatar's
// left (it faces them), 0.4 scene units at 0.25 m a unit; the body itself does not turn.
TEST(ViewerScene, TheHeadPoseMovesARiggedBodyAndTurnsOnlyItsHead) {
  AvatarKind kind;
  kind.path = testing::WriteTemp("scene_rigged.glb", testing::RiggedBody::Build().ToGlb()).string();
  Result<AvatarAsset> asset = LoadAvatarAsset(kind.path);
  ASSERT_TRUE(asset.ok()) << asset.message();
  kind.asset = std::make_unique<AvatarAsset>(std::move(asset).value());
  kind.map = std::make_unique<RetargetMap>(RetargetMap::Build(*kind.asset, nullptr));
  const int head = kind.asset->head_joint;
  const int hips = kind.asset->FindNode("mixamorig:Hips");
  ASSERT_GE(head, 0);
  ASSERT_GE(hips, 0);
  std::vector<AvatarKind> kinds;
  kinds.push_back(std::move(kind));
  ViewerScene scene(std::move(kinds), 1);
  ParticipantRoster roster(1);
  roster.Join(3);
  scene.SyncWithRoster(roster);
  SceneInputs inputs;
  inputs.roster = &roster;
  Frame first;  // The reference pose.
  ParticipantRoster::Apply(first, &roster.entries()[0]);
  scene.Compose(inputs);
  const AvatarState& state = *scene.shown()[0].state;
  const glm::vec3 head_before(state.NodeWorld(head)[3]), hips_before(state.NodeWorld(hips)[3]);
  Frame moved;
  moved.head.position_m = {0.1f, 0.0f, 0.0f};
  moved.head.rotation_wxyz = {std::cos(0.25f), 0.0f, std::sin(0.25f), 0.0f};  // 0.5 rad yaw.
  ParticipantRoster::Apply(moved, &roster.entries()[0]);
  scene.Compose(inputs);
  const glm::vec3 want(-0.4f, 0.0f, 0.0f);
  const glm::vec3 hips_after(state.NodeWorld(hips)[3]);
  EXPECT_NEAR(glm::length(hips_after - hips_before - want), 0.0f, 1e-4f);
  EXPECT_NEAR(glm::length(glm::vec3(state.NodeWorld(head)[3]) - head_before - want), 0.0f, 1e-4f);
  // The hips keep their orientation; the head turned by 0.5 rad about +y.
  const glm::vec3 hips_x = glm::normalize(glm::vec3(state.NodeWorld(hips)[0]));
  EXPECT_NEAR(hips_x.x, 1.0f, 1e-5f);
  const glm::vec3 head_x = glm::normalize(glm::vec3(state.NodeWorld(head)[0]));
  EXPECT_NEAR(std::acos(std::clamp(head_x.x, -1.0f, 1.0f)), 0.5f, 1e-3f);
}

// --- ViewControls

TEST(ViewControls, KeysToggleAndDragsMoveTheCameraUntilReset) {
  ViewControls controls;
  controls.Reframe(2, 16.0f / 9.0f, 10.0f, 5.0f);
  const OrbitCamera framed = controls.camera;
  EXPECT_FLOAT_EQ(framed.yaw_deg, 10.0f);
  InputEvents input;
  input.AddKey(ViewKey::kToggleEyes);
  input.AddKey(ViewKey::kToggleMorph);
  input.AddKey(ViewKey::kTogglePause);
  input.rotate_dx = 100.0f;  // 0.3 degree per pixel.
  controls.Apply(input, 720);
  EXPECT_TRUE(controls.eyes);
  EXPECT_TRUE(controls.cpu_morph);
  EXPECT_TRUE(controls.paused);
  EXPECT_TRUE(controls.camera_moved);
  EXPECT_NE(controls.camera.yaw_deg, framed.yaw_deg);
  // Someone joins: a camera the user moved stays where it is.
  const OrbitCamera moved = controls.camera;
  controls.Reframe(3, 16.0f / 9.0f, 10.0f, 5.0f);
  EXPECT_EQ(controls.camera.yaw_deg, moved.yaw_deg);
  EXPECT_EQ(controls.camera.distance, moved.distance);
  InputEvents reset;
  reset.AddKey(ViewKey::kResetCamera);
  reset.AddKey(ViewKey::kQuit);
  controls.Apply(reset, 720);
  EXPECT_FALSE(controls.camera_moved);
  EXPECT_EQ(controls.camera.yaw_deg, framed.yaw_deg);
  EXPECT_TRUE(controls.quit);
  // More presses in a frame than fit are dropped, not written past the end.
  InputEvents many;
  for (int i = 0; i < InputEvents::kMaxKeys + 5; ++i) many.AddKey(ViewKey::kToggleEyes);
  EXPECT_EQ(many.key_count, InputEvents::kMaxKeys);
}

// --- FormatParticipantStats

TEST(ParticipantStats, SaysLatencyLossConfidenceAndHealthOrWhyItFades) {
  char line[160];
  ParticipantStatsView view;
  FormatParticipantStats(view, line, sizeof line);
  EXPECT_STREQ(line, "no frames yet");
  view.have_frame = true;
  view.latency_ms = 61.6;
  view.buffer_ms = 40.2;
  view.loss = 0.021;
  view.confidence = 0.92f;
  FormatParticipantStats(view, line, sizeof line);
  EXPECT_STREQ(line, "latency 62 ms (buffer 40 ms), loss 2%, confidence 0.92");
  view.flags = kUpperFaceNoContact | kLipsNotFound;
  FormatParticipantStats(view, line, sizeof line);
  EXPECT_STREQ(line,
               "latency 62 ms (buffer 40 ms), loss 2%, confidence 0.92; upper face not in "
               "contact, lips not found");
  view.state = client::SampleState::kFading;
  view.silent_s = 0.34;
  FormatParticipantStats(view, line, sizeof line);
  EXPECT_STREQ(line, "no frames for 0.3 s: fading");
  // A short buffer gets a cut, terminated line, never an overrun.
  view.state = client::SampleState::kInterpolated;
  char tiny[12];
  FormatParticipantStats(view, tiny, sizeof tiny);
  EXPECT_EQ(std::string(tiny), "latency 62 ");
}

// --- ReconcileRoster

TEST(SessionSubscriptionRoster, ReconcileBringsTheRosterToTheServersList) {
  ParticipantRoster roster(2);
  roster.Join(1);
  roster.Join(2);
  const std::uint32_t now[] = {2, 3};
  EXPECT_TRUE(ReconcileRoster(now, &roster));
  ASSERT_EQ(roster.entries().size(), 2u);
  EXPECT_EQ(roster.entries()[0].participant_id, 2u);
  EXPECT_EQ(roster.entries()[1].participant_id, 3u);
  EXPECT_FALSE(ReconcileRoster(now, &roster));
  EXPECT_TRUE(ReconcileRoster({}, &roster));
  EXPECT_TRUE(roster.entries().empty());
}

}  // namespace
}  // namespace facecast::viewer
