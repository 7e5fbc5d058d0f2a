// Batched UDP I/O for the relay: recvmmsg into a fixed set of buffers, and sendmmsg of a queue of
// datagrams, each to its own address. All buffers are sized at construction; nothing is allocated
// per datagram. Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (the server thread).
#pragma once

#include <sys/socket.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "facecast/protocol/wire.h"

namespace facecast::server {

// A peer's socket address as the kernel gives it (IPv4 or IPv6).
struct RawAddress {
  sockaddr_storage storage{};
  socklen_t length = 0;

  bool operator==(const RawAddress& o) const;
  // The 18-byte form the challenge token binds to (IPv6 or IPv4-mapped, port big-endian).
  protocol::AddressBytes Bytes() const;
  static RawAddress Loopback4(std::uint16_t port);
};

// What one Flush() did.
struct FlushResult {
  int sent = 0;    // Datagrams the kernel took.
  int failed = 0;  // Datagrams dropped (would block, or an error for that datagram).
  std::uint64_t bytes = 0;
};

class UdpBatch {
 public:
  // `receive_batch` datagrams per Receive(); `send_capacity` datagrams queued before Flush().
  UdpBatch(int receive_batch, int send_capacity);
  UdpBatch(const UdpBatch&) = delete;
  UdpBatch& operator=(const UdpBatch&) = delete;

  // Reads up to receive_batch() datagrams from non-blocking `fd`; returns how many (0 when none).
  int Receive(int fd);
  std::span<const std::uint8_t> datagram(int i) const {
    return {recv_buffers_[i].data(), recv_msgs_[i].msg_len};
  }
  // Larger than kMaxDatagramBytes: the kernel cut it (MSG_TRUNC) or it filled the whole buffer.
  bool truncated(int i) const { return truncated_[i]; }
  const RawAddress& from(int i) const { return recv_addresses_[i]; }
  int receive_batch() const { return static_cast<int>(recv_buffers_.size()); }

  // The buffer of the next datagram to send (kMaxDatagramBytes); Commit() queues it. When the queue
  // is full, the next Begin() flushes it first to `fd` and adds what that did to `*result`.
  std::span<std::uint8_t> BeginSend(int fd, FlushResult* result);
  void CommitSend(const RawAddress& to, std::size_t size);
  // Sends every queued datagram with as few sendmmsg calls as the kernel allows.
  FlushResult Flush(int fd);
  int queued() const { return send_count_; }

 private:
  std::vector<std::array<std::uint8_t, protocol::kMaxDatagramBytes + 1>> recv_buffers_;
  std::vector<RawAddress> recv_addresses_;
  std::vector<iovec> recv_iov_;
  std::vector<mmsghdr> recv_msgs_;
  std::vector<bool> truncated_;
  std::vector<std::array<std::uint8_t, protocol::kMaxDatagramBytes>> send_buffers_;
  std::vector<RawAddress> send_addresses_;
  std::vector<iovec> send_iov_;
  std::vector<mmsghdr> send_msgs_;
  int send_count_ = 0;
};

}  // namespace facecast::server
