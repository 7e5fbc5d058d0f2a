#include "outbox.h"

namespace facecast::server {

using protocol::PacketType;

void Outbox::SendEncrypted(Connection& c, PacketType type, std::span<const std::uint8_t> plaintext,
                           std::uint64_t now) {
  auto buf = sink_.Begin();
  const std::size_t n = protocol::WriteEncrypted(type, false, 0, c.send_sequence++, plaintext,
                                                 c.keys.server_to_client, buf);
  sink_.Commit(c.address, n);
  c.last_send_us = now;
}

void Outbox::SendDisconnect(Connection& c, protocol::DisconnectReason reason, std::uint64_t now,
                            int copies) {
  const std::size_t size = codec_.WriteDisconnect(reason, plain_);
  for (int i = 0; i < copies; ++i) {
    SendEncrypted(c, PacketType::kDisconnect, std::span(plain_.data(), size), now);
  }
}

void Outbox::SendWelcome(Connection& c, const protocol::Welcome& w, std::uint64_t now) {
  const std::size_t size = codec_.WriteWelcome(w, plain_);
  SendEncrypted(c, PacketType::kWelcome, std::span(plain_.data(), size), now);
}

void Outbox::SendKeepalive(Connection& c, std::uint64_t client_time_us, std::uint64_t now) {
  const std::size_t size = codec_.WriteServerKeepalive({client_time_us, now}, plain_);
  SendEncrypted(c, PacketType::kKeepalive, std::span(plain_.data(), size), now);
}

void Outbox::SendControl(Connection& c, std::uint16_t first_id,
                         std::span<const protocol::RosterMessage> messages, std::uint64_t now) {
  const std::size_t size = codec_.WriteControl(first_id, messages, plain_);
  SendEncrypted(c, PacketType::kControl, std::span(plain_.data(), size), now);
}

void Outbox::SendDenied(protocol::DenyReason reason, const protocol::Key& s2c_token_key,
                        const RawAddress& to) {
  protocol::TokenNonce nonce;
  protocol::RandomBytes(nonce);
  auto buf = sink_.Begin();
  sink_.Commit(to, codec_.WriteDenied(reason, nonce, s2c_token_key, buf));
  counters_.denied_sent.Add();
}

void Outbox::SendChallenge(const protocol::ChallengeToken& ct, const protocol::Key& challenge_key,
                           const RawAddress& to) {
  protocol::ChallengeNonce nonce;
  protocol::RandomBytes(nonce);
  auto buf = sink_.Begin();
  sink_.Commit(to, protocol::WriteChallenge(ct, nonce, challenge_key, to.Bytes(), buf));
  counters_.challenges_sent.Add();
}

}  // namespace facecast::server
