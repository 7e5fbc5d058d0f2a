// The Facecast client library: join a session with a connect token, publish frames, and receive the
// roster and every other member's frames, jitter-buffered and interpolated (client/README.md).
//
//   auto client = facecast::client::Client::Create({.token = *ReadTokenFile("me.token")});
//   client->Publish(frame);                              // capture process, at its frame rate
//   while (client->PollEvent(&event)) { ... }            // roster: joined / left / timed out ...
//   client->Sample(id, Client::NowUs(), &frame);         // viewer, once per rendered frame
//
// A background thread owns the socket: it handshakes, answers the server, reconnects by itself
// after a timeout or a server restart while the token is valid, and fills the per-participant
// jitter buffers. When the token has expired (or the server says so) the client stops in
// State::kNeedToken and emits Event::kNeedToken: give it a fresh token with SetToken() and it
// connects again.
//
// Thread-safety: every member function may be called from any thread, concurrently; they serialise
// on one internal mutex held only briefly (no I/O waits under it). Publish and Sample allocate
// nothing.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "facecast/client/engine.h"
#include "facecast/client/jitter_buffer.h"
#include "facecast/client/token_source.h"
#include "facecast/protocol/token.h"
#include "facecast/shared/frame.h"
#include "facecast/shared/status.h"

namespace facecast::client {

class Client {
 public:
  // With a `source` (token_source.h), the client fetches its tokens from a token service: the
  // first one here unless `options.token` already holds one (UseTokenSource; either waits up to
  // source.wait_s for a service that cannot give one yet, WaitForToken), then again by
  // itself whenever it needs one (expiry, server lost or draining) and, while it cannot connect,
  // every 250 ms (or after a 429's Retry-After), moving to another server as soon as the service
  // names one. Every (re)connection
  // is logged: "connected to HOST:PORT at UNIX_SECONDS.FRACTION".
  static Result<std::unique_ptr<Client>> Create(const EngineOptions& options,
                                                const TokenSource& source = {});
  ~Client();  // Close()s.
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Local monotonic time in microseconds: the clock of Sample(), events and Frame::capture_time_us.
  static std::uint64_t NowUs();

  // Publishes a frame (capture_time_us in NowUs() time; participant_id is set by the server).
  // False when not connected or the token's role is subscribe.
  bool Publish(const Frame& frame);

  // The frame of `participant_id` to show at `now_us` (NowUs() time): interpolated between the two
  // frames around the playout time, held then faded to neutral when frames stop. False when that
  // participant is not in the roster or has sent nothing yet.
  bool Sample(std::uint32_t participant_id, std::uint64_t now_us, Frame* out,
              SampleState* state = nullptr);

  // Pops the oldest pending event; false when there is none. Events are kept in a bounded queue
  // (Engine::kEventQueue); when it overflows the oldest are dropped and counted in stats().
  // How `participant_id`'s frames arrive (buffer delay, jitter, loss); false when not in the
  // roster.
  bool Stats(std::uint32_t participant_id, MemberStats* out) const;
  bool PollEvent(Event* out);
  std::vector<Member> Roster() const;  // The other members, now.
  // The same into `out`, reusing its capacity: no allocation once it has room for the roster.
  void Roster(std::vector<Member>* out) const;
  State state() const;
  // HOST:PORT of the server it talks to now: the override, else its token's (after a failover or
  // a drain, the server the token service moved it to).
  std::string server_address() const;
  ClockEstimate clock() const;  // server time = local time + offset_us
  EngineStats stats() const;

  // Replaces the token (the "need a new token" path) and connects again with it.
  void SetToken(const protocol::ConnectToken& token);
  // Sends a disconnect and stops the thread. Idempotent.
  void Close();
  // Testing aid: moves to a new local UDP port as a NAT rebinding would; the session survives.
  Status SimulateAddressChange();

 private:
  struct Impl;
  explicit Client(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::client
