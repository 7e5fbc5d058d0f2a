// The single-threaded protocol engine behind Client: one UDP socket, the handshake and reconnect
// state machine, the control channel, clock estimation, the roster and one JitterBuffer per member.
// Client wraps it with a thread and a mutex; tools that drive many simulated participants from one
// thread (facecast-loadgen) use it directly: call Update(now) when fd() is readable or a few
// milliseconds have passed.
//
// Thread-safety: none; one thread at a time. Nothing here allocates per packet or per frame; the
// roster is sized from the server's Welcome (once per connection).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "facecast/client/jitter_buffer.h"
#include "facecast/protocol/replay_window.h"
#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"
#include "facecast/shared/frame.h"
#include "facecast/shared/status.h"

namespace facecast::client {

// The local monotonic clock in microseconds (steady_clock), the time base of the whole library.
std::uint64_t SteadyNowUs();

struct EngineOptions {
  protocol::ConnectToken token;
  std::string server_override;  // HOST:PORT to use instead of the token's (a proxy in tests).
  JitterOptions jitter;
  int handshake_resend_ms = 100;    // Requests/responses are repeated this often until answered.
  int handshake_timeout_ms = 3000;  // Give up one attempt after this long and back off.
  int keepalive_ms = 100;           // Keepalive (ping + control ack) interval.
  int reconnect_delay_ms = 250;     // Wait before reconnecting after a disconnect.
  bool auto_reconnect = true;
  // False: keep the clock offset at 0 (capture times go out and come in unconverted). For tools on
  // the server's own machine (facecast-loadgen), where the clocks are one and the same.
  bool estimate_clock = true;
  bool IsValid(std::string* why) const;
};

enum class State : std::uint8_t {
  kConnecting,  // Sending connection requests.
  kChallenged,  // Sending challenge responses.
  kConnected,
  kWaiting,    // Disconnected; reconnecting after reconnect_delay_ms.
  kNeedToken,  // The token expired: SetToken() to go on.
  kClosed,     // Close(), auto_reconnect off, or Disconnect(4 replaced): SetToken() to go on.
};
const char* ToString(State state);

struct Event {
  enum Kind : std::uint8_t {
    kConnected,     // participant_id = our own id.
    kDisconnected,  // reason: why (server stopping, timeout, replaced: then no reconnect).
    kJoined,        // Another member is in the session (also sent for everyone there when we join).
    kLeft,
    kTimedOut,
    kDenied,     // deny_reason: the server refused us (session or server full); we retry.
    kNeedToken,  // The token expired; nothing more happens until SetToken().
  };
  Kind kind = kConnected;
  std::uint32_t participant_id = 0;
  protocol::Role role = protocol::Role::kPublish;
  protocol::DisconnectReason reason = protocol::DisconnectReason::kClientLeft;
  protocol::DenyReason deny_reason = protocol::DenyReason::kSessionFull;
  std::uint64_t time_us = 0;
};
const char* ToString(Event::Kind kind);

struct Member {
  std::uint32_t participant_id = 0;
  protocol::Role role = protocol::Role::kPublish;
};

struct ClockEstimate {
  bool valid = false;
  std::int64_t offset_us = 0;  // server clock - local clock
  std::int64_t rtt_us = 0;     // of the sample the estimate comes from (the smallest recent RTT)
  int samples = 0;
};

struct EngineStats {
  std::uint64_t packets_in = 0, packets_out = 0, frames_sent = 0, frames_received = 0;
  std::uint64_t dropped = 0;  // Datagrams that failed to parse, authenticate or were replayed.
  // The same datagrams by why, indexed by protocol::DropReason (the server's reasons).
  std::array<std::uint64_t, protocol::kDropReasonCount> dropped_by_reason{};
  std::uint64_t connects = 0, events_dropped = 0;
};

class Engine {
 public:
  static constexpr int kEventQueue = 256;
  // Called for every frame accepted from the network, before the jitter buffer; capture_time_us is
  // already in the local clock. For measurement tools; must not block.
  using FrameHook = std::function<void(const Frame& frame, std::uint64_t arrival_us)>;

  explicit Engine(const EngineOptions& options);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  // Creates the socket and starts connecting.
  Status Open(std::uint64_t now_us);
  int fd() const { return fd_; }
  // Receives everything pending, then runs the timers (resends, keepalives, timeouts, reconnects).
  // `now_us` is SteadyNowUs() (== Client::NowUs()); each datagram is stamped when it is read.
  void Update(std::uint64_t now_us);
  bool Publish(const Frame& frame, std::uint64_t now_us);
  bool Sample(std::uint32_t participant_id, std::uint64_t now_us, Frame* out, SampleState* state);
  bool PollEvent(Event* out);
  void Roster(std::vector<Member>* out) const;
  void SetToken(const protocol::ConnectToken& token, std::uint64_t now_us);
  void Close(std::uint64_t now_us);
  Status Rebind();
  void set_frame_hook(FrameHook hook) { frame_hook_ = std::move(hook); }
  // Testing aid (fuzz targets): handles `datagram` as if it came from the server.
  void InjectForTest(std::span<const std::uint8_t> datagram, std::uint64_t now_us) {
    HandleDatagram(datagram, now_us);
  }

  State state() const { return state_; }
  const ClockEstimate& clock() const { return clock_; }
  const EngineStats& stats() const { return stats_; }
  std::uint32_t participant_id() const { return options_.token.participant_id; }

 private:
  struct Slot {
    bool used = false;
    Member member;
    JitterBuffer buffer;
  };
  void StartConnecting(std::uint64_t now_us);
  void Disconnected(protocol::DisconnectReason reason, std::uint64_t now_us);
  void Receive(std::uint64_t now_us);
  void HandleDatagram(std::span<const std::uint8_t> d, std::uint64_t now_us);
  void HandleEncrypted(std::span<const std::uint8_t> d, const protocol::Header& h,
                       std::uint64_t now_us);
  void ApplyRoster(const protocol::RosterMessage& m, std::uint64_t now_us);
  void SendKeepalive(std::uint64_t now_us);
  void SendEncrypted(protocol::PacketType type, std::span<const std::uint8_t> plaintext,
                     std::uint64_t now_us);
  void SendRaw(std::span<const std::uint8_t> bytes);
  void PushEvent(const Event& e);
  void Drop(protocol::DropReason why);
  void ClockSample(std::uint64_t sent_local, std::uint64_t server, std::uint64_t now_us);
  Slot* FindMember(std::uint32_t participant_id);

  EngineOptions options_;
  int fd_ = -1;
  std::array<std::uint8_t, 28> server_address_{};  // sockaddr_in or sockaddr_in6
  unsigned server_address_len_ = 0;
  State state_ = State::kClosed;
  std::uint64_t state_since_us_ = 0, wait_until_us_ = 0, last_send_us_ = 0, last_keepalive_us_ = 0,
                last_stamp_us_ = 0, last_recv_us_ = 0, last_handshake_send_us_ = 0;
  protocol::Salt client_salt_{};
  protocol::ChallengeNonce challenge_nonce_{};
  std::array<std::uint8_t, protocol::kSealedChallengeBytes> challenge_sealed_{};
  protocol::ConnectionKeys keys_;
  std::uint16_t connection_id_ = 0;
  std::uint8_t own_slot_ = 0;
  std::uint64_t timeout_us_ = 5'000'000;
  std::uint64_t send_sequence_ = 1;
  protocol::ReplayWindow replay_;
  std::uint16_t next_control_id_ = 0;
  std::vector<Slot> slots_;
  std::array<Event, kEventQueue> events_{};
  int event_head_ = 0, event_count_ = 0;
  std::array<std::pair<std::int64_t, std::int64_t>, 16> clock_samples_{};  // (rtt, offset)
  int clock_next_ = 0, clock_count_ = 0;
  ClockEstimate clock_;
  EngineStats stats_;
  FrameHook frame_hook_;
  std::array<std::uint8_t, protocol::kMaxDatagramBytes + 1> recv_buffer_{};
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> plain_{};
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> send_buffer_{};
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> control_plain_{};  // Plaintexts we write.
  protocol::PlaintextCodec codec_;  // Reused protobuf messages: no allocation once warm.
};

}  // namespace facecast::client
