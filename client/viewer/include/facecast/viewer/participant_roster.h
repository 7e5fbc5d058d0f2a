// Who is shown: one avatar slot per remote participant of a session, in join order, each assigned
// an avatar from the --avatar list round-robin (the k-th participant to join gets avatar k mod n,
// so a participant keeps its avatar while others come and go). GPU-free and network-free: the
// viewer feeds it the client library's roster events. Join/Leave allocate (rarely); nothing else
// does.
#pragma once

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
    bool has_reference =
        false;  // The first head pose seen, that later poses are taken relative to.
    HeadPose reference;
  };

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
