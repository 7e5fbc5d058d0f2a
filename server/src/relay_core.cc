#include "relay_core.h"

#include <utility>

namespace facecast::server {

using protocol::DropReason;
using protocol::PacketType;

namespace {

std::uint64_t RandomU64() {
  std::uint8_t b[8];
  protocol::RandomBytes(b);
  return protocol::GetU64(b);
}

}  // namespace

RelayCore::RelayCore(const Config& config, int index, int threads, int sessions, DatagramSink& sink,
                     RelayLinks links)
    : state(config, index, threads, sessions),
      outbox(sink, state.counters),
      control(state, outbox),
      members(state, control, links.owners),
      handshake(state, members, control, outbox, links.owners, links.keys, links.draining,
                std::move(links.forward)),
      relay(state, members, control, outbox),
      timers(state, members, control, outbox, links.owners, links.timers),
      source_limiter_(config.rate_buckets, config.source_rate, config.source_burst, RandomU64()) {}

void RelayCore::HandleDatagram(std::span<const std::uint8_t> d, bool truncated,
                               const RawAddress& from, std::uint64_t now) {
  Counters& counters = state.counters;
  counters.packets_in.Add();
  counters.bytes_in.Add(d.size());
  if (truncated || d.size() > protocol::kMaxDatagramBytes)
    return state.Drop(DropReason::kTooLarge, from);
  const protocol::AddressBytes ab = from.Bytes();
  if (!source_limiter_.Allow(ab.data(), ab.size(), now))
    return state.Drop(DropReason::kRateLimited, from);
  protocol::Header h;
  const DropReason r = protocol::ReadHeader(d, true, &h);
  if (r != DropReason::kNone) return state.Drop(r, from);
  switch (h.type) {
    case PacketType::kConnectionRequest:
      return handshake.HandleRequest(d, from, ab, now);
    case PacketType::kChallengeResponse:
      return handshake.HandleResponse(d, from, ab, now);
    default:
      return relay.HandleEncrypted(d, h, from, now);
  }
}

}  // namespace facecast::server
