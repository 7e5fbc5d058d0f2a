// Who is shown: one avatar slot per remote participant of a session, in join order, each assigned
// an avatar from the --avatar list round-robin (the k-th participant to join gets avatar k mod n,
// so a participant keeps its avatar while others come and go). GPU-free and network-free: the
// viewer feeds it the client library's roster events. Join/Leave allocate (rarely); nothing else
// does.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "facecast/shared/frame.h"

namespace facecast::viewer {

class ParticipantRoster {
 public:
  struct Entry {
    std::uint32_t participant_id = 0;
    int avatar = 0;     // Index into the avatar list.
    std::string label;  // "participant 7".
    // The first tracked head pose, that later positions are taken relative to.
    bool has_reference = false;
    HeadPose reference;
    // What is shown: the last frame's values, except for the groups that frame marks as lost
    // (kUpperFaceNoContact, kLowerFaceLost, kHeadPoseLost), which hold their last good values.
    std::array<float, kChannelCount> weights{};
    HeadPose head;
  };

  // Takes a sampled frame into `entry` as described above. Allocates nothing.
  static void Apply(const Frame& frame, Entry* entry);

  explicit ParticipantRoster(int avatar_count);
  // False when already present.
  bool Join(std::uint32_t participant_id);
  // False when absent.
  bool Leave(std::uint32_t participant_id);

  const std::vector<Entry>& entries() const { return entries_; }
  std::vector<Entry>& entries() { return entries_; }

 private:
  int avatar_count_;
  int joined_ = 0;
  std::vector<Entry> entries_;
};

}  // namespace facecast::viewer
