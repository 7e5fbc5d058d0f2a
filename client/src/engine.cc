#include "facecast/client/engine.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>

#include "facecast/protocol/replay_window.h"
#include "facecast/shared/clock.h"
#include "facecast/shared/endpoint.h"
#include "facecast/shared/frame_codec.h"
#include "facecast/shared/log.h"

namespace facecast::client {

using protocol::PacketType;

const char* ToString(State state) {
  switch (state) {
    case State::kConnecting:
      return "connecting";
    case State::kChallenged:
      return "challenged";
    case State::kConnected:
      return "connected";
    case State::kWaiting:
      return "waiting";
    case State::kNeedToken:
      return "need_token";
    case State::kClosed:
      return "closed";
  }
  return "?";
}

const char* ToString(Event::Kind kind) {
  switch (kind) {
    case Event::kConnected:
      return "connected";
    case Event::kDisconnected:
      return "disconnected";
    case Event::kJoined:
      return "joined";
    case Event::kLeft:
      return "left";
    case Event::kTimedOut:
      return "timed_out";
    case Event::kDenied:
      return "denied";
    case Event::kNeedToken:
      return "need_token";
  }
  return "?";
}

std::uint64_t SteadyNowUs() { return facecast::NowUs(); }

void EngineOptions::Register(OptionsItf* opts) {
  opts->Register("handshake-resend-ms", &handshake_resend_ms,
                 "connection requests and challenge responses are repeated this often", "MS");
  opts->Register("handshake-timeout-ms", &handshake_timeout_ms,
                 "give up one connection attempt after this long, say why and back off", "MS");
  opts->Register("keepalive-ms", &keepalive_ms, "keepalive (ping and control ack) interval", "MS");
  opts->Register("reconnect-delay-ms", &reconnect_delay_ms,
                 "wait this long before reconnecting after a disconnect", "MS");
}

bool EngineOptions::IsValid(std::string* why) const {
  if (token.participant_id == 0) {
    *why = "token: no participant id (was a token file read?)";
    return false;
  }
  if (handshake_resend_ms < 10 || handshake_timeout_ms < handshake_resend_ms || keepalive_ms < 10 ||
      reconnect_delay_ms < 0) {
    *why =
        "timers: expected handshake_resend_ms >= 10, handshake_timeout_ms >= it, keepalive_ms >= "
        "10";
    return false;
  }
  return jitter.IsValid(why);
}

// The engine's state and its handlers, behind Engine's narrow surface.
struct Engine::Impl {
  explicit Impl(const EngineOptions& options) : options_(options) {}
  ~Impl();
  Status Open(std::uint64_t now_us);
  void Update(std::uint64_t now_us);
  bool Publish(const Frame& frame, std::uint64_t now_us);
  bool Sample(std::uint32_t participant_id, std::uint64_t now_us, Frame* out, SampleState* state);
  bool PollEvent(Event* out);
  void Roster(std::vector<Member>* out) const;
  void SetToken(const protocol::ConnectToken& token, std::uint64_t now_us);
  void Close(std::uint64_t now_us);
  Status Rebind();
  std::uint32_t participant_id() const { return options_.token.participant_id; }

  struct Slot {
    bool used = false;
    Member member;
    JitterBuffer buffer;
    std::uint64_t frames = 0;
    std::uint64_t last_arrival_us = 0;
  };
  void StartConnecting(std::uint64_t now_us);
  void Disconnected(protocol::DisconnectReason reason, std::uint64_t now_us);
  void Receive(std::uint64_t now_us);
  void HandleDatagram(std::span<const std::uint8_t> d, std::uint64_t now_us);
  // Authenticates an encrypted packet (replay window, AEAD), then hands its plaintext to the
  // handler of its type.
  void HandleEncrypted(std::span<const std::uint8_t> d, const protocol::Header& h,
                       std::uint64_t now_us);
  void OnWelcome(std::span<const std::uint8_t> plain, std::uint64_t now_us);
  void OnControl(std::span<const std::uint8_t> plain, std::uint64_t now_us);
  void OnKeepalive(std::span<const std::uint8_t> plain, std::uint64_t now_us);
  void OnFrame(std::span<const std::uint8_t> plain, std::uint64_t now_us);
  void OnDisconnect(std::span<const std::uint8_t> plain, std::uint64_t now_us);
  // The one way into kWaiting: a fresh attempt starts `delay_us` from now.
  void ReconnectAfter(std::uint64_t delay_us, std::uint64_t now_us);
  void NeedToken(std::uint64_t now_us);
  void ApplyRoster(const protocol::RosterMessage& m, std::uint64_t now_us);
  void SendKeepalive(std::uint64_t now_us);
  void SendEncrypted(protocol::PacketType type, std::span<const std::uint8_t> plaintext,
                     std::uint64_t now_us);
  void SendRaw(std::span<const std::uint8_t> bytes);
  void PushEvent(const Event& e);
  void Drop(protocol::DropReason why);
  void ClockSample(std::uint64_t sent_local, std::uint64_t server, std::uint64_t now_us);
  Slot* FindMember(std::uint32_t participant_id);
  const Slot* FindMember(std::uint32_t participant_id) const;
  bool Stats(std::uint32_t participant_id, MemberStats* out) const;

  EngineOptions options_;
  int fd_ = -1;
  std::array<std::uint8_t, 28> server_address_{};  // sockaddr_in or sockaddr_in6
  unsigned server_address_len_ = 0;
  State state_ = State::kClosed;
  std::uint64_t state_since_us_ = 0, wait_until_us_ = 0, last_send_us_ = 0, last_keepalive_us_ = 0,
                last_stamp_us_ = 0, last_recv_us_ = 0, last_handshake_send_us_ = 0;
  protocol::Salt client_salt_{};
  protocol::ChallengeNonce challenge_nonce_{};
  protocol::SealedChallenge challenge_sealed_{};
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

Engine::Impl::~Impl() {
  if (fd_ >= 0) ::close(fd_);
}

namespace {

Status ResolveHostPort(const std::string& text, std::array<std::uint8_t, 28>* out, unsigned* len) {
  Result<Endpoint> endpoint = ParseHostPort(text);
  if (!endpoint.ok()) return endpoint.status();
  out->fill(0);
  if (!endpoint->ipv6) {
    sockaddr_in v4{};
    inet_pton(AF_INET, endpoint->host.c_str(), &v4.sin_addr);
    v4.sin_family = AF_INET;
    v4.sin_port = htons(endpoint->port);
    std::memcpy(out->data(), &v4, sizeof v4);
    *len = sizeof v4;
    return Status::Ok();
  }
  sockaddr_in6 v6{};
  inet_pton(AF_INET6, endpoint->host.c_str(), &v6.sin6_addr);
  v6.sin6_family = AF_INET6;
  v6.sin6_port = htons(endpoint->port);
  std::memcpy(out->data(), &v6, sizeof v6);
  *len = sizeof v6;
  return Status::Ok();
}

}  // namespace

Status Engine::Impl::Open(std::uint64_t now_us) {
  std::string why;
  if (!options_.IsValid(&why)) return Status::Error(why);
  if (!protocol::InitCrypto()) return Status::Error("libsodium failed to initialise");
  const std::string& address =
      options_.server_override.empty() ? options_.token.server_address : options_.server_override;
  if (Status s = ResolveHostPort(address, &server_address_, &server_address_len_); !s.ok())
    return Status::Error("server address: " + s.message());
  FACECAST_RETURN_IF_ERROR(Rebind());
  StartConnecting(now_us);
  return Status::Ok();
}

Status Engine::Impl::Rebind() {
  const int family = reinterpret_cast<const sockaddr*>(server_address_.data())->sa_family;
  const int fd = ::socket(family, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return Status::Error(std::string("socket: ") + std::strerror(errno));
  // connect(): the kernel then delivers datagrams from the server only.
  if (::connect(fd, reinterpret_cast<const sockaddr*>(server_address_.data()),
                server_address_len_) != 0) {
    const int e = errno;
    ::close(fd);
    return Status::Error(std::string("connect: ") + std::strerror(e));
  }
  if (fd_ >= 0) ::close(fd_);
  fd_ = fd;
  return Status::Ok();
}

void Engine::Impl::Drop(protocol::DropReason why) {
  ++stats_.dropped;
  ++stats_.dropped_by_reason[static_cast<std::size_t>(why)];
}

void Engine::Impl::PushEvent(const Event& e) {
  if (event_count_ == kEventQueue) {
    event_head_ = (event_head_ + 1) % kEventQueue;
    --event_count_;
    ++stats_.events_dropped;
  }
  events_[(event_head_ + event_count_) % kEventQueue] = e;
  ++event_count_;
}

bool Engine::Impl::PollEvent(Event* out) {
  if (event_count_ == 0) return false;
  *out = events_[event_head_];
  event_head_ = (event_head_ + 1) % kEventQueue;
  --event_count_;
  return true;
}

void Engine::Impl::StartConnecting(std::uint64_t now_us) {
  if (options_.token.expire_unix_s <= protocol::UnixNowSeconds()) {
    state_ = State::kNeedToken;
    state_since_us_ = now_us;
    PushEvent({.kind = Event::kNeedToken, .participant_id = participant_id(), .time_us = now_us});
    return;
  }
  protocol::RandomBytes(client_salt_);
  state_ = State::kConnecting;
  state_since_us_ = now_us;
  last_handshake_send_us_ = 0;
}

void Engine::Impl::Disconnected(protocol::DisconnectReason reason, std::uint64_t now_us) {
  for (Slot& s : slots_) s.used = false;
  Event e;
  e.kind = Event::kDisconnected;
  e.participant_id = participant_id();
  e.reason = reason;
  e.time_us = now_us;
  PushEvent(e);
  // Replaced: another holder of this token connected after us. Reconnecting would replace it in
  // turn, forever; stop and let the application decide (SetToken() connects again).
  if (options_.refresh_token_on_loss && reason != protocol::DisconnectReason::kReplaced &&
      reason != protocol::DisconnectReason::kClientLeft) {
    NeedToken(now_us);  // Server lost or draining: the token service knows where to go now.
  } else if (options_.auto_reconnect && reason != protocol::DisconnectReason::kReplaced) {
    ReconnectAfter(std::uint64_t(options_.reconnect_delay_ms) * 1000, now_us);
  } else {
    state_ = State::kClosed;
    state_since_us_ = now_us;
  }
}

void Engine::Impl::NeedToken(std::uint64_t now_us) {
  state_ = State::kNeedToken;
  state_since_us_ = now_us;
  PushEvent({.kind = Event::kNeedToken, .participant_id = participant_id(), .time_us = now_us});
}

void Engine::Impl::ReconnectAfter(std::uint64_t delay_us, std::uint64_t now_us) {
  state_ = State::kWaiting;  // Update() starts a fresh attempt (new client salt) at wait_until_us_.
  state_since_us_ = now_us;
  wait_until_us_ = now_us + delay_us;
}

void Engine::Impl::SendRaw(std::span<const std::uint8_t> bytes) {
  if (::send(fd_, bytes.data(), bytes.size(), MSG_DONTWAIT) == static_cast<ssize_t>(bytes.size())) {
    ++stats_.packets_out;
  }
}

void Engine::Impl::SendEncrypted(PacketType type, std::span<const std::uint8_t> plaintext,
                                 std::uint64_t now_us) {
  const std::size_t n = protocol::WriteEncrypted(type, true, connection_id_, send_sequence_++,
                                                 plaintext, keys_.client_to_server, send_buffer_);
  SendRaw(std::span(send_buffer_.data(), n));
  last_send_us_ = now_us;
}

void Engine::Impl::SendKeepalive(std::uint64_t now_us) {
  const std::size_t size = codec_.WriteClientKeepalive({now_us, next_control_id_}, control_plain_);
  SendEncrypted(PacketType::kKeepalive, std::span(control_plain_.data(), size), now_us);
  last_keepalive_us_ = now_us;
}

void Engine::Impl::Update(std::uint64_t now_us) {
  if (state_ == State::kClosed || fd_ < 0) return;
  Receive(now_us);
  // Timers run on a clock no older than any datagram's stamp (unsigned differences below).
  now_us = std::max(now_us, last_stamp_us_);
  switch (state_) {
    case State::kConnecting:
    case State::kChallenged: {
      if (now_us - state_since_us_ > std::uint64_t(options_.handshake_timeout_ms) * 1000) {
        // Nobody answered: back off, then start over with a fresh salt (or ask for a new token).
        if (options_.refresh_token_on_loss) {
          NeedToken(now_us);
        } else {
          ReconnectAfter(std::uint64_t(options_.reconnect_delay_ms) * 1000, now_us);
        }
        break;
      }
      if (last_handshake_send_us_ != 0 &&
          now_us - last_handshake_send_us_ < std::uint64_t(options_.handshake_resend_ms) * 1000) {
        break;
      }
      last_handshake_send_us_ = now_us;
      if (state_ == State::kConnecting) {
        protocol::ConnectionRequest r;
        r.expire_unix_s = options_.token.expire_unix_s;
        r.token_nonce = options_.token.nonce;
        r.sealed_token = options_.token.sealed;
        r.client_salt = client_salt_;
        SendRaw(std::span(send_buffer_.data(), protocol::WriteConnectionRequest(r, send_buffer_)));
      } else {
        SendRaw(std::span(
            send_buffer_.data(),
            protocol::WriteChallengeResponse(challenge_nonce_, challenge_sealed_, send_buffer_)));
      }
      break;
    }
    case State::kConnected:
      if (now_us - last_recv_us_ > timeout_us_) {
        Disconnected(protocol::DisconnectReason::kTimedOut, now_us);
        break;
      }
      // Keepalives carry the clock pings and the control ack, so they go out on schedule even while
      // frames flow.
      if (now_us - last_keepalive_us_ >= std::uint64_t(options_.keepalive_ms) * 1000)
        SendKeepalive(now_us);
      break;
    case State::kWaiting:
      if (now_us >= wait_until_us_) StartConnecting(now_us);
      break;
    case State::kNeedToken:
    case State::kClosed:
      break;
  }
}

void Engine::Impl::Receive(std::uint64_t now_us) {
  for (int i = 0; i < 256; ++i) {
    const ssize_t n = ::recv(fd_, recv_buffer_.data(), recv_buffer_.size(), MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      continue;  // ECONNREFUSED (nobody at the server port yet) and the like: try again later.
    }
    ++stats_.packets_in;
    // Stamp each datagram when it is read: round trips for the clock estimate must not include the
    // time this loop spent on earlier datagrams.
    const std::uint64_t at = std::max(now_us, SteadyNowUs());
    last_stamp_us_ = at;
    HandleDatagram(std::span<const std::uint8_t>(recv_buffer_.data(), static_cast<std::size_t>(n)),
                   at);
  }
}

void Engine::Impl::HandleDatagram(std::span<const std::uint8_t> d, std::uint64_t now_us) {
  protocol::Header h;
  if (const protocol::DropReason why = protocol::ReadHeader(d, false, &h); !protocol::Ok(why)) {
    Drop(why);
    return;
  }
  switch (h.type) {
    case PacketType::kChallenge: {
      if (state_ != State::kConnecting) return Drop(protocol::DropReason::kUnexpected);
      if (const protocol::DropReason why = protocol::ReadChallengeBytes(
              d, PacketType::kChallenge, &challenge_nonce_, &challenge_sealed_);
          !protocol::Ok(why)) {
        return Drop(why);
      }
      state_ = State::kChallenged;
      last_handshake_send_us_ = 0;  // Answer at once.
      keys_ = protocol::DeriveConnectionKeys(options_.token.client_to_server_key,
                                             options_.token.server_to_client_key, client_salt_,
                                             challenge_nonce_);
      return;
    }
    case PacketType::kDenied: {
      protocol::DenyReason reason;
      if (state_ != State::kConnecting && state_ != State::kChallenged)
        return Drop(protocol::DropReason::kUnexpected);
      if (const protocol::DropReason why =
              codec_.ReadDenied(d, options_.token.server_to_client_key, &reason);
          !protocol::Ok(why)) {
        return Drop(why);
      }
      if (reason == protocol::DenyReason::kTokenExpired) {
        state_ = State::kNeedToken;
        PushEvent(
            {.kind = Event::kNeedToken, .participant_id = participant_id(), .time_us = now_us});
        return;
      }
      Event e;
      e.kind = Event::kDenied;
      e.deny_reason = reason;
      e.time_us = now_us;
      PushEvent(e);
      ReconnectAfter(1'000'000, now_us);  // Back off a second before asking again.
      return;
    }
    default:
      return HandleEncrypted(d, h, now_us);
  }
}

void Engine::Impl::HandleEncrypted(std::span<const std::uint8_t> d, const protocol::Header& h,
                                   std::uint64_t now_us) {
  if (state_ == State::kChallenged && h.type == PacketType::kWelcome) {
    // The first packet of a new connection: a fresh replay window for the fresh keys.
    replay_.Reset();
  } else if (state_ != State::kConnected) {
    return Drop(protocol::DropReason::kUnexpected);
  }
  if (!replay_.Check(h.sequence)) return Drop(protocol::DropReason::kReplayed);
  const int n = protocol::OpenEncrypted(d, h, keys_.server_to_client, plain_);
  if (n < 0) return Drop(protocol::DropReason::kDecryptFailed);
  replay_.Accept(h.sequence);
  last_recv_us_ = now_us;
  const std::span<const std::uint8_t> p(plain_.data(), static_cast<std::size_t>(n));
  switch (h.type) {
    case PacketType::kWelcome:
      return OnWelcome(p, now_us);
    case PacketType::kControl:
      return OnControl(p, now_us);
    case PacketType::kKeepalive:
      return OnKeepalive(p, now_us);
    case PacketType::kFrame:
      return OnFrame(p, now_us);
    case PacketType::kDisconnect:
      return OnDisconnect(p, now_us);
    default:
      return Drop(protocol::DropReason::kBadPrefix);  // A type the server does not send.
  }
}

void Engine::Impl::OnWelcome(std::span<const std::uint8_t> p, std::uint64_t now_us) {
  protocol::Welcome w;
  if (state_ != State::kChallenged) return;
  if (const protocol::DropReason why = codec_.ReadWelcome(p, &w); !protocol::Ok(why))
    return Drop(why);
  connection_id_ = w.connection_id;
  own_slot_ = w.slot;
  timeout_us_ = std::uint64_t(w.timeout_ms) * 1000;
  send_sequence_ = 1;
  next_control_id_ = 0;
  if (slots_.size() != w.max_participants)
    slots_.resize(w.max_participants, Slot{false, {}, JitterBuffer(options_.jitter)});
  for (Slot& s : slots_) s.used = false;
  state_ = State::kConnected;
  state_since_us_ = now_us;
  ++stats_.connects;
  // A first clock estimate from the Welcome (error at most one round trip).
  if (clock_count_ == 0 && options_.estimate_clock) {
    clock_.valid = true;
    const std::uint64_t sent = last_handshake_send_us_ != 0 ? last_handshake_send_us_ : now_us;
    clock_.offset_us = static_cast<std::int64_t>(w.server_time_us) -
                       static_cast<std::int64_t>(sent + (now_us - sent) / 2);
    clock_.rtt_us = static_cast<std::int64_t>(now_us - sent);
  }
  PushEvent({.kind = Event::kConnected,
             .participant_id = participant_id(),
             .role = options_.token.role,
             .time_us = now_us});
  SendKeepalive(now_us);
}

void Engine::Impl::OnControl(std::span<const std::uint8_t> p, std::uint64_t now_us) {
  protocol::ControlPacket control;
  if (const protocol::DropReason why =
          codec_.ReadControl(p, static_cast<int>(slots_.size()), &control);
      protocol::Ok(why)) {
    for (int i = 0; i < control.count; ++i) {
      const auto id = static_cast<std::uint16_t>(control.first_id + i);
      if (id != next_control_id_) continue;  // Old (already applied) or after a gap (resent later).
      ApplyRoster(control.messages[i], now_us);
      ++next_control_id_;
    }
  } else {
    Drop(why);
  }
  SendKeepalive(now_us);  // Ack at once.
}

void Engine::Impl::OnKeepalive(std::span<const std::uint8_t> p, std::uint64_t now_us) {
  protocol::ServerKeepalive pong;
  if (const protocol::DropReason why = codec_.ReadServerKeepalive(p, &pong); !protocol::Ok(why)) {
    return Drop(why);
  }
  const std::uint64_t echoed = pong.echoed_client_time_us;
  if (echoed != 0 && echoed <= now_us) ClockSample(echoed, pong.server_time_us, now_us);
}

void Engine::Impl::OnFrame(std::span<const std::uint8_t> p, std::uint64_t now_us) {
  if (p.size() < 2 || p[0] >= slots_.size()) return Drop(protocol::DropReason::kMalformed);
  // A slot with no roster entry: its join has not arrived yet (or it left); PROTOCOL.md.
  if (!slots_[p[0]].used) return Drop(protocol::DropReason::kUnexpected);
  Slot& slot = slots_[p[0]];
  Frame frame;
  if (DecodeFrame(p.subspan(1), &frame) != DecodeError::kNone)
    return Drop(protocol::DropReason::kMalformed);
  frame.participant_id = slot.member.participant_id;  // The server's word, not the sender's.
  // On the wire capture times are in the server clock; back to ours.
  frame.capture_time_us = static_cast<std::uint64_t>(
      static_cast<std::int64_t>(frame.capture_time_us) - clock_.offset_us);
  ++stats_.frames_received;
  if (frame_hook_) frame_hook_(frame, now_us);
  slot.buffer.Insert(frame, now_us);
  ++slot.frames;
  slot.last_arrival_us = now_us;
}

void Engine::Impl::OnDisconnect(std::span<const std::uint8_t> p, std::uint64_t now_us) {
  protocol::DisconnectReason reason;
  if (const protocol::DropReason why = codec_.ReadDisconnect(p, &reason); !protocol::Ok(why))
    return Drop(why);
  Disconnected(reason, now_us);
}

void Engine::Impl::ApplyRoster(const protocol::RosterMessage& m, std::uint64_t now_us) {
  if (m.slot >= slots_.size() || m.slot == own_slot_) return;
  Slot& s = slots_[m.slot];
  Event e;
  e.participant_id = m.participant_id;
  e.role = m.role;
  e.time_us = now_us;
  if (m.kind == protocol::RosterKind::kJoin) {
    if (s.used && s.member.participant_id == m.participant_id) return;
    s.used = true;
    s.member = {m.participant_id, m.role};
    s.buffer.Reset();
    s.frames = 0;
    s.last_arrival_us = 0;
    e.kind = Event::kJoined;
  } else {
    if (!s.used || s.member.participant_id != m.participant_id) return;
    s.used = false;
    e.kind = m.kind == protocol::RosterKind::kTimeout ? Event::kTimedOut : Event::kLeft;
  }
  PushEvent(e);
}

void Engine::Impl::ClockSample(std::uint64_t sent_local, std::uint64_t server,
                               std::uint64_t now_us) {
  if (!options_.estimate_clock) return;
  const std::int64_t rtt = static_cast<std::int64_t>(now_us - sent_local);
  const std::int64_t offset = static_cast<std::int64_t>(server) -
                              static_cast<std::int64_t>(sent_local + (now_us - sent_local) / 2);
  clock_samples_[clock_next_] = {rtt, offset};
  clock_next_ = (clock_next_ + 1) % static_cast<int>(clock_samples_.size());
  clock_count_ = std::min<int>(clock_count_ + 1, clock_samples_.size());
  // NTP's idea: the sample with the smallest round trip has the smallest asymmetry error.
  int best = 0;
  for (int i = 1; i < clock_count_; ++i) {
    if (clock_samples_[i].first < clock_samples_[best].first) best = i;
  }
  clock_.valid = true;
  clock_.rtt_us = clock_samples_[best].first;
  clock_.offset_us = clock_samples_[best].second;
  clock_.samples = clock_count_;
}

bool Engine::Impl::Publish(const Frame& frame, std::uint64_t now_us) {
  if (state_ != State::kConnected || options_.token.role != protocol::Role::kPublish) return false;
  Frame wire = frame;
  wire.participant_id = participant_id();
  wire.capture_time_us = static_cast<std::uint64_t>(
      static_cast<std::int64_t>(frame.capture_time_us) + clock_.offset_us);
  std::uint8_t payload[kMaxFramePayloadBytes];
  const std::size_t n = EncodeFrame(wire, payload);
  if (n == 0) return false;
  SendEncrypted(PacketType::kFrame, std::span(payload, n), now_us);
  ++stats_.frames_sent;
  return true;
}

Engine::Impl::Slot* Engine::Impl::FindMember(std::uint32_t participant_id) {
  for (Slot& s : slots_) {
    if (s.used && s.member.participant_id == participant_id) return &s;
  }
  return nullptr;
}

const Engine::Impl::Slot* Engine::Impl::FindMember(std::uint32_t participant_id) const {
  for (const Slot& s : slots_) {
    if (s.used && s.member.participant_id == participant_id) return &s;
  }
  return nullptr;
}

bool Engine::Impl::Stats(std::uint32_t participant_id, MemberStats* out) const {
  const Slot* s = FindMember(participant_id);
  if (!s) return false;
  out->frames_received = s->frames;
  out->last_arrival_us = s->last_arrival_us;
  out->buffer_delay_ms = s->buffer.delay_us() / 1000.0;
  out->jitter_ms = s->buffer.jitter_us() / 1000.0;
  out->loss = s->buffer.loss();
  return true;
}

bool Engine::Impl::Sample(std::uint32_t participant_id, std::uint64_t now_us, Frame* out,
                          SampleState* state) {
  Slot* s = FindMember(participant_id);
  return s != nullptr && s->buffer.Sample(now_us, out, state);
}

void Engine::Impl::Roster(std::vector<Member>* out) const {
  out->clear();
  for (const Slot& s : slots_) {
    if (s.used) out->push_back(s.member);
  }
}

void Engine::Impl::SetToken(const protocol::ConnectToken& token, std::uint64_t now_us) {
  if (state_ == State::kConnected) Close(now_us);
  const bool moved =
      options_.server_override.empty() && token.server_address != options_.token.server_address;
  options_.token = token;
  for (Slot& s : slots_) s.used = false;
  if (moved) {
    // Another server (failover, drain): a socket connect()ed to the new address.
    Status s = ResolveHostPort(token.server_address, &server_address_, &server_address_len_);
    if (s.ok()) s = Rebind();
    if (!s.ok()) {
      Drop(protocol::DropReason::kMalformed);
      NeedToken(now_us);
      return;
    }
  }
  StartConnecting(now_us);
}

void Engine::Impl::Close(std::uint64_t now_us) {
  if (state_ == State::kConnected) {
    const std::size_t size =
        codec_.WriteDisconnect(protocol::DisconnectReason::kClientLeft, control_plain_);
    for (int i = 0; i < 3; ++i) {
      SendEncrypted(PacketType::kDisconnect, std::span(control_plain_.data(), size), now_us);
    }
  }
  state_ = State::kClosed;
}

Engine::Engine(const EngineOptions& options) : impl_(std::make_unique<Impl>(options)) {}
Engine::~Engine() = default;
Status Engine::Open(std::uint64_t now_us) { return impl_->Open(now_us); }
int Engine::fd() const { return impl_->fd_; }
void Engine::Update(std::uint64_t now_us) { impl_->Update(now_us); }
bool Engine::Publish(const Frame& frame, std::uint64_t now_us) {
  return impl_->Publish(frame, now_us);
}
bool Engine::Sample(std::uint32_t participant_id, std::uint64_t now_us, Frame* out,
                    SampleState* state) {
  return impl_->Sample(participant_id, now_us, out, state);
}
bool Engine::Stats(std::uint32_t participant_id, MemberStats* out) const {
  return impl_->Stats(participant_id, out);
}
bool Engine::PollEvent(Event* out) { return impl_->PollEvent(out); }
void Engine::Roster(std::vector<Member>* out) const { impl_->Roster(out); }
void Engine::SetToken(const protocol::ConnectToken& token, std::uint64_t now_us) {
  impl_->SetToken(token, now_us);
}
void Engine::Close(std::uint64_t now_us) { impl_->Close(now_us); }
Status Engine::Rebind() { return impl_->Rebind(); }
void Engine::set_frame_hook(FrameHook hook) { impl_->frame_hook_ = std::move(hook); }
void Engine::InjectForTest(std::span<const std::uint8_t> datagram, std::uint64_t now_us) {
  impl_->HandleDatagram(datagram, now_us);
}
State Engine::state() const { return impl_->state_; }
const ClockEstimate& Engine::clock() const { return impl_->clock_; }
const EngineStats& Engine::stats() const { return impl_->stats_; }
std::uint32_t Engine::participant_id() const { return impl_->participant_id(); }

}  // namespace facecast::client
