#include "load_participant.h"

#include <arpa/inet.h>
#include <unistd.h>

#include <cstring>
#include <utility>

#include "facecast/shared/endpoint.h"
#include "facecast/shared/frame_codec.h"

namespace facecast::load {

using protocol::DropReason;
using protocol::PacketType;

Result<SocketAddress> ResolveLiteral(const std::string& host_port) {
  Result<Endpoint> e = ParseHostPort(host_port);
  if (!e.ok()) return e.status();
  SocketAddress a;
  if (e->ipv6) {
    auto* s = reinterpret_cast<sockaddr_in6*>(&a.storage);
    s->sin6_family = AF_INET6;
    s->sin6_port = htons(e->port);
    if (::inet_pton(AF_INET6, e->host.c_str(), &s->sin6_addr) != 1)
      return Status::Error("'" + host_port + "': not an IPv6 address");
    a.length = sizeof(sockaddr_in6);
  } else {
    auto* s = reinterpret_cast<sockaddr_in*>(&a.storage);
    s->sin_family = AF_INET;
    s->sin_port = htons(e->port);
    if (::inet_pton(AF_INET, e->host.c_str(), &s->sin_addr) != 1)
      return Status::Error("'" + host_port + "': not an IPv4 address");
    a.length = sizeof(sockaddr_in);
  }
  return a;
}

Participant::Participant(const protocol::ConnectToken& token) : token_(token) {}

Participant::~Participant() {
  if (fd_ >= 0) ::close(fd_);
}

Participant::Participant(Participant&& o) noexcept
    : token_(std::move(o.token_)),
      fd_(std::exchange(o.fd_, -1)),
      salt_(o.salt_),
      keys_(o.keys_),
      connected_(o.connected_),
      ack_due_(o.ack_due_),
      connection_id_(o.connection_id_),
      slot_(o.slot_),
      max_slots_(o.max_slots_),
      send_sequence_(o.send_sequence_),
      next_control_id_(o.next_control_id_),
      others_(o.others_),
      frame_sequence_(o.frame_sequence_) {}

Status Participant::Open(int family, int receive_buffer) {
  fd_ = ::socket(family, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) return Status::Error(std::string("socket: ") + std::strerror(errno));
  ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
  sockaddr_storage any{};
  any.ss_family = static_cast<sa_family_t>(family);
  const socklen_t len = family == AF_INET6 ? sizeof(sockaddr_in6) : sizeof(sockaddr_in);
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&any), len) != 0)
    return Status::Error(std::string("bind: ") + std::strerror(errno));
  return Status::Ok();
}

std::uint16_t Participant::local_port() const {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
  return a.ss_family == AF_INET6 ? ntohs(reinterpret_cast<sockaddr_in6*>(&a)->sin6_port)
                                 : ntohs(reinterpret_cast<sockaddr_in*>(&a)->sin_port);
}

std::size_t Participant::WriteRequest(std::span<std::uint8_t> out) {
  protocol::ConnectionRequest r{token_.expire_unix_s, token_.nonce, token_.sealed, {}};
  protocol::RandomBytes(r.client_salt);
  salt_ = r.client_salt;
  return protocol::WriteConnectionRequest(r, out);
}

Participant::Got Participant::Handle(std::span<const std::uint8_t> d, std::uint64_t now_us,
                                     protocol::PlaintextCodec& codec, std::span<std::uint8_t> reply,
                                     std::size_t* reply_size, std::uint64_t* latency_us) {
  *reply_size = 0;
  if (d.empty()) return Got::kDropped;
  const auto type = static_cast<PacketType>(d[0] & 0x0f);
  if (d[0] == static_cast<std::uint8_t>(PacketType::kChallenge)) {
    if (connected_) return Got::kDropped;
    protocol::ChallengeNonce nonce;
    protocol::SealedChallenge sealed;
    if (protocol::ReadChallengeBytes(d, PacketType::kChallenge, &nonce, &sealed) !=
        DropReason::kNone)
      return Got::kDropped;
    keys_ = protocol::DeriveConnectionKeys(token_.client_to_server_key, token_.server_to_client_key,
                                           salt_, nonce);
    *reply_size = protocol::WriteChallengeResponse(nonce, sealed, reply);
    return Got::kNothing;
  }
  if (type == PacketType::kDenied) {
    protocol::DenyReason why;
    return codec.ReadDenied(d, token_.server_to_client_key, &why) == DropReason::kNone
               ? Got::kDenied
               : Got::kDropped;
  }
  protocol::Header h;
  if (protocol::ReadHeader(d, false, &h) != DropReason::kNone) return Got::kDropped;
  const int n = protocol::OpenEncrypted(d, h, keys_.server_to_client, plain_);
  if (n < 0) return Got::kDropped;
  const std::span<const std::uint8_t> p(plain_.data(), static_cast<std::size_t>(n));
  switch (h.type) {
    case PacketType::kWelcome: {
      protocol::Welcome w;
      if (codec.ReadWelcome(p, &w) != DropReason::kNone) return Got::kDropped;
      connected_ = true;
      connection_id_ = w.connection_id;
      slot_ = w.slot;
      max_slots_ = w.max_participants;
      return Got::kWelcome;
    }
    case PacketType::kControl:
      OnControl(p, codec);
      return Got::kControl;
    case PacketType::kFrame: {
      Frame f;
      if (p.size() < 2 || DecodeFrame(p.subspan(1), &f) != DecodeError::kNone) return Got::kDropped;
      *latency_us = now_us > f.capture_time_us ? now_us - f.capture_time_us : 0;
      return Got::kFrame;
    }
    default:
      return Got::kNothing;  // Keepalives; a Disconnect ends the run anyway.
  }
}

void Participant::OnControl(std::span<const std::uint8_t> p, protocol::PlaintextCodec& codec) {
  protocol::ControlPacket c;
  if (codec.ReadControl(p, max_slots_, &c) != DropReason::kNone) return;
  for (int i = 0; i < c.count; ++i) {
    if (static_cast<std::uint16_t>(c.first_id + i) != next_control_id_) continue;
    ++next_control_id_;
    const protocol::RosterMessage& m = c.messages[static_cast<std::size_t>(i)];
    if (m.slot == slot_) continue;  // Our own join.
    others_ += m.kind == protocol::RosterKind::kJoin ? 1 : -1;
  }
  ack_due_ = true;
}

std::size_t Participant::WriteFrame(std::uint64_t now_us, std::span<std::uint8_t> out) {
  Frame f;
  for (float& w : f.weights) w = 0.5f;
  f.sequence = frame_sequence_++;
  f.capture_time_us = now_us;
  std::array<std::uint8_t, kMaxFramePayloadBytes> payload;
  const std::size_t n = EncodeFrame(f, payload);
  return protocol::WriteEncrypted(PacketType::kFrame, true, connection_id_, send_sequence_++,
                                  std::span(payload.data(), n), keys_.client_to_server, out);
}

std::size_t Participant::WriteAck(std::uint64_t now_us, protocol::PlaintextCodec& codec,
                                  std::span<std::uint8_t> out) {
  std::array<std::uint8_t, protocol::kMaxClientKeepaliveBytes> plain;
  const std::size_t n = codec.WriteClientKeepalive({now_us, next_control_id_}, plain);
  ack_due_ = false;
  return protocol::WriteEncrypted(PacketType::kKeepalive, true, connection_id_, send_sequence_++,
                                  std::span(plain.data(), n), keys_.client_to_server, out);
}

}  // namespace facecast::load
