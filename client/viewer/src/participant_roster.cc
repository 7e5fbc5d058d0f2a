#include "facecast/viewer/participant_roster.h"

#include <algorithm>

#include "facecast/shared/status.h"

namespace facecast::viewer {

ParticipantRoster::ParticipantRoster(int avatar_count) : avatar_count_(avatar_count) {
  FACECAST_CHECK(avatar_count > 0);
}

void ParticipantRoster::Apply(const Frame& frame, Entry* entry) {
  const bool upper_lost = (frame.flags & kUpperFaceNoContact) != 0;
  const bool lower_lost = (frame.flags & kLowerFaceLost) != 0;
  for (int c = 0; c < kChannelCount; ++c) {
    if (c < kFirstLowerChannel ? upper_lost : lower_lost) continue;
    entry->weights[static_cast<std::size_t>(c)] = frame.weights[static_cast<std::size_t>(c)];
  }
  if (frame.flags & kHeadPoseLost) return;
  entry->head = frame.head;
  if (!entry->has_reference) {
    entry->reference = frame.head;
    entry->has_reference = true;
  }
}

bool ParticipantRoster::Join(std::uint32_t participant_id) {
  for (const Entry& e : entries_) {
    if (e.participant_id == participant_id) return false;
  }
  Entry entry;
  entry.participant_id = participant_id;
  entry.avatar = joined_++ % avatar_count_;
  entry.label = "participant " + std::to_string(participant_id);
  entries_.push_back(std::move(entry));
  return true;
}

bool ParticipantRoster::Leave(std::uint32_t participant_id) {
  const auto it = std::find_if(entries_.begin(), entries_.end(),
                               [&](const Entry& e) { return e.participant_id == participant_id; });
  if (it == entries_.end()) return false;
  entries_.erase(it);
  return true;
}

}  // namespace facecast::viewer
