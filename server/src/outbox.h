// What a relay thread sends, written and sealed: encrypted packets to a member (each under its
// server-to-client key with the member's next sequence number), and the handshake answers
// (Challenge, Denied) to an address. The datagrams go to a DatagramSink: the socket's send batch in
// the server, a recorder in tests. Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (its relay thread).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "facecast/protocol/token.h"
#include "facecast/protocol/wire.h"
#include "facecast/server/server.h"
#include "relay_state.h"
#include "udp_batch.h"

namespace facecast::server {

// Where a relay thread's datagrams go.
class DatagramSink {
 public:
  // The buffer (kMaxDatagramBytes) of the next datagram; Commit() queues its first `size` bytes
  // to `to`.
  virtual std::span<std::uint8_t> Begin() = 0;
  virtual void Commit(const RawAddress& to, std::size_t size) = 0;
  // Sends everything queued (at the end of a batch, a hand-off or a tick).
  virtual void Flush() = 0;

 protected:
  ~DatagramSink() = default;
};

class Outbox {
 public:
  Outbox(DatagramSink& sink, Counters& counters) : sink_(sink), counters_(counters) {}
  Outbox(const Outbox&) = delete;
  Outbox& operator=(const Outbox&) = delete;

  void SendEncrypted(Connection& c, protocol::PacketType type,
                     std::span<const std::uint8_t> plaintext, std::uint64_t now);
  // `copies` identical Disconnects (each with its own sequence number), for lossy paths.
  void SendDisconnect(Connection& c, protocol::DisconnectReason reason, std::uint64_t now,
                      int copies);
  void SendWelcome(Connection& c, const protocol::Welcome& w, std::uint64_t now);
  // The server's keepalive: `client_time_us` echoes the client's (0 when the server sends it on
  // its own).
  void SendKeepalive(Connection& c, std::uint64_t client_time_us, std::uint64_t now);
  // One Control packet: `messages` have ids first_id, first_id + 1, ...
  void SendControl(Connection& c, std::uint16_t first_id,
                   std::span<const protocol::RosterMessage> messages, std::uint64_t now);
  void SendDenied(protocol::DenyReason reason, const protocol::Key& s2c_token_key,
                  const RawAddress& to);
  void SendChallenge(const protocol::ChallengeToken& ct, const protocol::Key& challenge_key,
                     const RawAddress& to);
  void Flush() { sink_.Flush(); }

 private:
  DatagramSink& sink_;
  Counters& counters_;
  protocol::PlaintextCodec codec_;  // Reused protobuf messages: no allocation once warm.
  std::array<std::uint8_t, protocol::kMaxDatagramBytes> plain_{};  // The plaintexts we write.
};

}  // namespace facecast::server
