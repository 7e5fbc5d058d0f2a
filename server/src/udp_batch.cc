#include "udp_batch.h"

#include <netinet/in.h>

#include <cstring>

namespace facecast::server {

bool RawAddress::operator==(const RawAddress& o) const {
  if (storage.ss_family != o.storage.ss_family) return false;
  if (storage.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&storage);
    const auto* b = reinterpret_cast<const sockaddr_in*>(&o.storage);
    return a->sin_port == b->sin_port && a->sin_addr.s_addr == b->sin_addr.s_addr;
  }
  const auto* a = reinterpret_cast<const sockaddr_in6*>(&storage);
  const auto* b = reinterpret_cast<const sockaddr_in6*>(&o.storage);
  return a->sin6_port == b->sin6_port &&
         std::memcmp(&a->sin6_addr, &b->sin6_addr, sizeof a->sin6_addr) == 0;
}

protocol::AddressBytes RawAddress::Bytes() const {
  if (storage.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&storage);
    return protocol::MakeAddressBytes(
        std::span(reinterpret_cast<const std::uint8_t*>(&a->sin_addr), 4), true,
        ntohs(a->sin_port));
  }
  const auto* a = reinterpret_cast<const sockaddr_in6*>(&storage);
  return protocol::MakeAddressBytes(
      std::span(reinterpret_cast<const std::uint8_t*>(&a->sin6_addr), 16), false,
      ntohs(a->sin6_port));
}

RawAddress RawAddress::Loopback4(std::uint16_t port) {
  RawAddress r;
  auto* a = reinterpret_cast<sockaddr_in*>(&r.storage);
  a->sin_family = AF_INET;
  a->sin_port = htons(port);
  a->sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  r.length = sizeof(sockaddr_in);
  return r;
}

UdpBatch::UdpBatch(int receive_batch, int send_capacity)
    : recv_buffers_(receive_batch),
      recv_addresses_(receive_batch),
      recv_iov_(receive_batch),
      recv_msgs_(receive_batch),
      truncated_(receive_batch),
      send_buffers_(send_capacity),
      send_addresses_(send_capacity),
      send_iov_(send_capacity),
      send_msgs_(send_capacity) {}

int UdpBatch::Receive(int fd) {
  const int batch = receive_batch();
  for (int i = 0; i < batch; ++i) {
    recv_iov_[i] = {recv_buffers_[i].data(), recv_buffers_[i].size()};
    mmsghdr& m = recv_msgs_[i];
    m.msg_hdr = {};
    m.msg_hdr.msg_name = &recv_addresses_[i].storage;
    m.msg_hdr.msg_namelen = sizeof(sockaddr_storage);
    m.msg_hdr.msg_iov = &recv_iov_[i];
    m.msg_hdr.msg_iovlen = 1;
    m.msg_len = 0;
  }
  const int n =
      ::recvmmsg(fd, recv_msgs_.data(), static_cast<unsigned>(batch), MSG_DONTWAIT, nullptr);
  if (n <= 0) return 0;
  for (int i = 0; i < n; ++i) {
    recv_addresses_[i].length = recv_msgs_[i].msg_hdr.msg_namelen;
    // The buffer is one byte larger than any valid datagram: filling it means "too large".
    truncated_[i] = (recv_msgs_[i].msg_hdr.msg_flags & MSG_TRUNC) != 0 ||
                    recv_msgs_[i].msg_len > protocol::kMaxDatagramBytes;
  }
  return n;
}

std::span<std::uint8_t> UdpBatch::BeginSend(int fd, FlushResult* result) {
  if (send_count_ == static_cast<int>(send_buffers_.size())) {
    const FlushResult r = Flush(fd);
    result->sent += r.sent;
    result->failed += r.failed;
    result->bytes += r.bytes;
  }
  return send_buffers_[send_count_];
}

void UdpBatch::CommitSend(const RawAddress& to, std::size_t size) {
  send_addresses_[send_count_] = to;
  send_iov_[send_count_] = {send_buffers_[send_count_].data(), size};
  ++send_count_;
}

FlushResult UdpBatch::Flush(int fd) {
  FlushResult result;
  int sent = 0;
  while (sent < send_count_) {
    for (int i = sent; i < send_count_; ++i) {
      mmsghdr& m = send_msgs_[i];
      m.msg_hdr = {};
      m.msg_hdr.msg_name = &send_addresses_[i].storage;
      m.msg_hdr.msg_namelen = send_addresses_[i].length;
      m.msg_hdr.msg_iov = &send_iov_[i];
      m.msg_hdr.msg_iovlen = 1;
      m.msg_len = 0;
    }
    const int r = ::sendmmsg(fd, &send_msgs_[sent], static_cast<unsigned>(send_count_ - sent), 0);
    if (r <= 0) {
      // Would block or an error for the first datagram: drop that one and go on with the rest.
      ++result.failed;
      ++sent;
      continue;
    }
    for (int i = sent; i < sent + r; ++i) result.bytes += send_iov_[i].iov_len;
    result.sent += r;
    sent += r;
  }
  send_count_ = 0;
  return result;
}

}  // namespace facecast::server
