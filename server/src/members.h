// Who is in this relay thread's sessions: a member joins (a free connection takes a slot), rejoins
// (same slot, fresh keys) or leaves (its slot is freed, the others are told, an empty session is
// closed and its ownership given up). Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (its relay thread).
#pragma once

#include <cstdint>

#include "control_sender.h"
#include "facecast/protocol/wire.h"
#include "relay_state.h"
#include "session_directory.h"
#include "udp_batch.h"

namespace facecast::server {

class Members {
 public:
  Members(RelayState& state, ControlSender& control, SessionDirectory& owners)
      : state_(state), control_(control), owners_(owners) {}
  Members(const Members&) = delete;
  Members& operator=(const Members&) = delete;

  // (Re)starts connection `c` in `slot` of `session` for the challenge's token: fresh keys from
  // the token, the client's salt and the challenge nonce; sequence, replay window, rate limit and
  // control channel from the start.
  void InitConnection(Connection& c, int session, int slot, const protocol::ChallengeToken& ct,
                      const protocol::ChallengeNonce& nonce, const RawAddress& from,
                      std::uint64_t now);
  // `c` leaves (kLeave) or timed out (kTimeout): the others are told.
  void RemoveConnection(Connection& c, protocol::RosterKind kind, std::uint64_t now);
  // Closes session `s` when nobody is left, and gives up its ownership.
  void CloseIfEmpty(int s);

 private:
  RelayState& state_;
  ControlSender& control_;
  SessionDirectory& owners_;
};

}  // namespace facecast::server
