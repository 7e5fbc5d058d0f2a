#include "facecast/viewer/viewer_scene.h"

#include <algorithm>
#include <filesystem>
#include <glm/gtc/matrix_transform.hpp>

#include "facecast/shared/log.h"
#include "facecast/viewer/scene_layout.h"

namespace facecast::viewer {

ViewerScene::ViewerScene(std::vector<AvatarKind> kinds, std::uint32_t eye_seed)
    : kinds_(std::move(kinds)), eye_seed_(eye_seed) {}

ShownAvatar ViewerScene::Make(int kind, std::uint32_t participant, std::string label,
                              std::size_t index) const {
  ShownAvatar s;
  s.kind = kind;
  s.participant_id = participant;
  s.label = std::move(label);
  s.state = std::make_unique<AvatarState>(*kinds_[static_cast<std::size_t>(kind)].asset);
  ProceduralEyesOptions eye_options;
  eye_options.seed = eye_seed_ + (participant ? participant : static_cast<std::uint32_t>(index));
  s.eyes = std::make_unique<ProceduralEyes>(eye_options);
  return s;
}

void ViewerScene::ShowEveryKind(const std::vector<std::string>& labels) {
  shown_.clear();
  for (std::size_t i = 0; i < kinds_.size(); ++i) {
    std::string label =
        i < labels.size() ? labels[i] : std::filesystem::path(kinds_[i].path).stem().string();
    shown_.push_back(Make(static_cast<int>(i), 0, std::move(label), i));
  }
}

bool ViewerScene::SyncWithRoster(const ParticipantRoster& roster) {
  const auto& entries = roster.entries();
  const bool same = entries.size() == shown_.size() &&
                    std::equal(entries.begin(), entries.end(), shown_.begin(),
                               [](const ParticipantRoster::Entry& e, const ShownAvatar& s) {
                                 return e.participant_id == s.participant_id;
                               });
  if (same) return false;
  std::vector<ShownAvatar> next;
  next.reserve(entries.size());
  for (const auto& entry : entries) {
    auto it = std::find_if(shown_.begin(), shown_.end(), [&](const ShownAvatar& s) {
      return s.state && s.participant_id == entry.participant_id;
    });
    if (it != shown_.end()) {
      next.push_back(std::move(*it));
      continue;
    }
    next.push_back(Make(entry.avatar, entry.participant_id, entry.label, next.size()));
    FACECAST_LOG_INFO("%s shown as %s", entry.label.c_str(),
                      kinds_[static_cast<std::size_t>(entry.avatar)].path.c_str());
  }
  shown_ = std::move(next);
  return true;
}

void ViewerScene::Compose(const SceneInputs& inputs) {
  const int count = static_cast<int>(shown_.size());
  for (int i = 0; i < count; ++i) {
    ShownAvatar& s = shown_[static_cast<std::size_t>(i)];
    const AvatarKind& kind = kinds_[static_cast<std::size_t>(s.kind)];
    const bool pinned_head = inputs.pinned_head && inputs.pinned_head->has_value();
    HeadPose head = pinned_head ? **inputs.pinned_head : HeadPose{};
    HeadPose reference;
    sources_.fill(0.0f);
    if (inputs.roster && static_cast<std::size_t>(i) < inputs.roster->entries().size()) {
      const ParticipantRoster::Entry& entry = inputs.roster->entries()[static_cast<std::size_t>(i)];
      std::copy(entry.weights.begin(), entry.weights.end(), sources_.begin());
      if (!pinned_head) {
        head = entry.head;
        reference = entry.reference;
      }
    } else if (inputs.played) {
      std::copy(inputs.played->begin(), inputs.played->end(), sources_.begin());
    }
    for (const auto& [channel, value] : inputs.pins)
      sources_[static_cast<std::size_t>(channel)] = value;
    if (inputs.eyes) s.eyes->Update(inputs.eye_dt_s, &sources_);
    kind.map->Apply(sources_, s.state->target_weights());
    glm::quat left_eye, right_eye;
    VrmEyeRotations(*kind.asset, sources_, &left_eye, &right_eye);
    s.state->SetEyeRotations(left_eye, right_eye);
    const glm::mat4 head_transform = HeadPoseTransform(head, reference, AssetCentre(*kind.asset),
                                                       AssetUnitsPerMetre(*kind.asset));
    if (s.state->rigged()) {
      // A rigged body is not turned: the pose turns its neck and head joints. The pose's position
      // (the offset HeadPoseTransform gives its pivot, clamped as for a head) moves the whole body,
      // so the head stays on its neck where its joint is.
      s.state->SetHeadRotation(glm::quat_cast(glm::mat3(head_transform)));
      const glm::vec3 pivot = AssetCentre(*kind.asset);
      const glm::vec3 moved = glm::vec3(head_transform * glm::vec4(pivot, 1.0f)) - pivot;
      s.state->Update(SlotPlacement(*kind.asset, i, count, glm::translate(glm::mat4(1.0f), moved)));
    } else {
      s.state->Update(SlotPlacement(*kind.asset, i, count, head_transform));
    }
  }
}

}  // namespace facecast::viewer
