// The viewer as a subscribe-only member of a live session: the client library's roster events in,
// jitter-buffered frames out, and -- because a viewer pointed at a server that is not there must
// not look like one in an empty session -- what to tell the user when the session cannot be had.
//
// What it says when the session cannot be had is the client library's ConnectionWatch, the same
// words every tool that connects uses (no answer, refused, token expired, replaced).
//
// Thread-safety: one thread (the viewer's render loop). Poll and Sample allocate nothing except
// when the roster changes.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "facecast/client/client.h"
#include "facecast/client/connection_watch.h"
#include "facecast/shared/status.h"
#include "facecast/viewer/participant_roster.h"

namespace facecast::viewer {

// What the viewer's --stats shows of one participant, from the frame it shows and the client's
// MemberStats.
struct ParticipantStatsView {
  bool have_frame = false;  // Anything received yet.
  double latency_ms = 0.0;  // Age of the shown frame: now - its capture time (transit + buffer).
  double buffer_ms = 0.0;   // The jitter buffer's playout delay.
  double loss = 0.0;        // Estimated fraction of frames lost.
  double silent_s = 0.0;    // Since the last frame arrived.
  float confidence = 0.0f;  // The sender's.
  std::uint8_t flags = 0;   // The shown frame's FrameFlag bits.
  client::SampleState state = client::SampleState::kInterpolated;
};

// One line such as "latency 62 ms (buffer 40 ms), loss 2%, confidence 0.92; lips not found", or
// why the face is fading ("no frames for 3.2 s: fading"). Writes at most `size` bytes
// (NUL-terminated) and allocates nothing.
void FormatParticipantStats(const ParticipantStatsView& view, char* out, std::size_t size);

// Brings `roster` to exactly `publishers` (the session as the server reports it on a (re)connect):
// those gone leave, the new join in the given order. True when anything changed.
bool ReconcileRoster(std::span<const std::uint32_t> publishers, ParticipantRoster* roster);

struct SessionSubscriptionOptions {
  std::string server;      // HOST:PORT, overriding the token's address.
  std::string token_path;  // A connect token file (facecast-token).
  client::EngineOptions
      engine;             // The timers and the jitter buffer; token and server come from above.
  std::string token_url;  // Or a token service (client/README.md, "Tokens from a token service").
  std::uint32_t participant = 0;                       // With token_url.
  double token_wait_s = client::TokenSource{}.wait_s;  // With token_url: --token-wait.
};

class SessionSubscription {
 public:
  static Result<std::unique_ptr<SessionSubscription>> Open(
      const SessionSubscriptionOptions& options);
  ~SessionSubscription();  // Leaves the session (the server sees a Disconnect, not a timeout).

  // Applies pending roster events to `roster`; true when it changed. `now_us`: Client::NowUs().
  bool Poll(std::uint64_t now_us, ParticipantRoster* roster);
  // The frame of `participant_id` to show now; false when there is none yet.
  bool Sample(std::uint32_t participant_id, std::uint64_t now_us, Frame* frame,
              client::SampleState* state = nullptr);
  bool Stats(std::uint32_t participant_id, client::MemberStats* out) const {
    return client_->Stats(participant_id, out);
  }

  bool connected() const { return watch_.connected(); }
  bool ever_connected() const { return watch_.ever_connected(); }
  // "" while all is well (or still within the first handshake).
  const std::string& problem() const { return watch_.problem(); }
  // Nothing but a new token or a restart helps (expired token, replaced by another connection).
  bool fatal() const { return watch_.fatal(); }
  // HOST:PORT of the server joined now (after a failover, the one it moved to).
  const std::string& server() const { return server_; }

 private:
  SessionSubscription(SessionSubscriptionOptions options, std::unique_ptr<client::Client> client,
                      std::uint64_t opened_us, const client::EngineOptions& engine);
  void OnEvent(const client::Event& event, ParticipantRoster* roster, bool* changed);

  SessionSubscriptionOptions options_;
  std::unique_ptr<client::Client> client_;
  std::string server_;  // The server of the last connect (or the first token's until then).
  client::ConnectionWatch watch_;
  std::vector<std::uint32_t> publishers_;  // Scratch for a (re)connect's roster.
};

}  // namespace facecast::viewer
