// The server's side of the handshake (PROTOCOL.md, "Handshake"): a ConnectionRequest whose token
// opens is answered with a stateless Challenge (or Denied when the token expired, or its session or
// the server is full); a ChallengeResponse whose challenge opens for the sender's address admits
// the member on the relay thread that owns its session. A request or response that reached another
// thread is verified there and handed over to the owner (a Handoff), which alone may change its
// sessions. Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (its relay thread). The session directory and `draining` are
// shared by every relay thread.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <span>

#include "control_sender.h"
#include "facecast/protocol/rate_limiter.h"
#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"
#include "facecast/shared/log.h"
#include "members.h"
#include "outbox.h"
#include "relay_state.h"
#include "session_directory.h"
#include "udp_batch.h"

namespace facecast::server {

// A connect request or challenge response that reached a relay thread other than its session's
// owner, verified there and handed over (the owner alone may change its sessions).
struct Handoff {
  bool response = false;  // false: a ConnectionRequest to answer with a Challenge.
  int hops = 0;
  RawAddress from;
  protocol::ConnectionRequest request;  // request
  protocol::PrivateToken token;         // request
  protocol::ChallengeToken challenge;   // response
  protocol::ChallengeNonce nonce{};     // response
};

struct HandshakeKeys {
  protocol::Key shared_key{};     // Opens the connect tokens.
  protocol::Key challenge_key{};  // Seals our challenges: this process only.
};

class Handshake {
 public:
  // Posts a hand-off to relay thread `owner` (which then calls Receive() on its own thread).
  using ForwardFn = std::function<void(int owner, const Handoff& h)>;
  // `draining`: a draining server answers new members with Denied (server full).
  Handshake(RelayState& state, Members& members, ControlSender& control, Outbox& outbox,
            SessionDirectory& owners, const HandshakeKeys& keys, const std::atomic<bool>& draining,
            ForwardFn forward);
  Handshake(const Handshake&) = delete;
  Handshake& operator=(const Handshake&) = delete;

  // Datagrams of these types from `from` (`ab`: its address bytes), header already read.
  void HandleRequest(std::span<const std::uint8_t> d, const RawAddress& from,
                     const protocol::AddressBytes& ab, std::uint64_t now);
  void HandleResponse(std::span<const std::uint8_t> d, const RawAddress& from,
                      const protocol::AddressBytes& ab, std::uint64_t now);
  // A hand-off from another relay thread. The caller flushes the control messages and sends.
  void Receive(const Handoff& h, std::uint64_t now);

 private:
  void Forward(int owner, Handoff h);
  void Offer(const Handoff& h, std::uint64_t now);
  void Admit(const Handoff& h, std::uint64_t now);
  void SendWelcome(Connection& c, std::uint64_t now);
  static std::uint64_t RandomU64();

  RelayState& state_;
  Members& members_;
  ControlSender& control_;
  Outbox& outbox_;
  SessionDirectory& owners_;
  const HandshakeKeys keys_;
  const std::atomic<bool>& draining_;
  ForwardFn forward_;
  protocol::SourceRateLimiter handshake_limiter_;  // Per source, before any crypto.
  // A client (or a holder of a valid token) reconnecting in a loop must not flood the log: every
  // replacement is counted (connections_replaced), at most 5 per 10 s are logged.
  RateLimitedLog replace_log_{5, std::chrono::seconds(10)};
};

}  // namespace facecast::server
