// Who is on screen and what each avatar shows this frame, GPU-free and network-free: the viewer's
// model, between the session (or a CSV, or pinned values) and the renderer.
//
// Without a session every loaded avatar is shown once. With one, the scene follows the
// ParticipantRoster: one avatar per publishing participant, in roster order, keeping the state of
// those already shown (their procedural eyes go on where they were) as others come and go.
// Compose() turns this frame's inputs into each avatar's morph-target weights and placement.
//
// Not thread-safe. SyncWithRoster allocates when someone joins; Compose allocates nothing.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "facecast/shared/arkit_curves.h"
#include "facecast/shared/frame.h"
#include "facecast/viewer/avatar_asset.h"
#include "facecast/viewer/avatar_state.h"
#include "facecast/viewer/participant_roster.h"
#include "facecast/viewer/procedural_eyes.h"
#include "facecast/viewer/retarget.h"

namespace facecast::viewer {

// One avatar of the --avatar list, shared by every participant shown with it.
struct AvatarKind {
  std::string path;
  std::unique_ptr<AvatarAsset> asset;
  std::unique_ptr<RetargetMap> map;
};

// One avatar on screen.
struct ShownAvatar {
  int kind = 0;
  std::uint32_t participant_id = 0;  // 0 without a session.
  std::string label;
  std::unique_ptr<AvatarState> state;
  std::unique_ptr<ProceduralEyes> eyes;
};

// This frame's inputs to Compose.
struct SceneInputs {
  const ChannelWeights* played = nullptr;  // From --play, when there is no roster.
  const ParticipantRoster* roster = nullptr;
  std::span<const std::pair<int, float>> pins;  // --set channel=value, over everything else.
  const std::optional<HeadPose>* pinned_head = nullptr;
  bool eyes = false;  // Procedural eyes.
  double eye_dt_s = 0.0;
};

class ViewerScene {
 public:
  // Every kind needs its asset and map. `eye_seed`: avatar i (or participant p) blinks with seed
  // eye_seed + i (or + p).
  ViewerScene(std::vector<AvatarKind> kinds, std::uint32_t eye_seed);

  // Without a session: every kind once, labelled by `labels[i]` or its file name.
  void ShowEveryKind(const std::vector<std::string>& labels);
  // With one: the roster's participants, in its order. True when who is shown changed.
  bool SyncWithRoster(const ParticipantRoster& roster);
  // Weights (played or the roster entry's, then pins, then procedural eyes) through each kind's
  // retargeting map, and each avatar's placement in its slot with its head pose. With a roster,
  // shown()[i] is roster.entries()[i] (SyncWithRoster keeps them aligned).
  void Compose(const SceneInputs& inputs);

  const std::vector<AvatarKind>& kinds() const { return kinds_; }
  std::vector<AvatarKind>& kinds() { return kinds_; }
  const std::vector<ShownAvatar>& shown() const { return shown_; }

 private:
  ShownAvatar Make(int kind, std::uint32_t participant, std::string label, std::size_t index) const;

  std::vector<AvatarKind> kinds_;
  std::uint32_t eye_seed_;
  std::vector<ShownAvatar> shown_;
  SourceWeights sources_{};
};

}  // namespace facecast::viewer
