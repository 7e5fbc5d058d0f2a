#include "relay_state.h"

#include <netinet/in.h>

#include <algorithm>
#include <asio.hpp>
#include <cstdio>
#include <cstring>
#include <span>

namespace facecast::server {

RelayState::RelayState(const Config& c, int i, int n, int sessions_per_thread)
    : config(c), index(i), threads(n), sessions(sessions_per_thread, c.max_participants) {
  const int count = sessions_per_thread * config.max_participants;
  connections.resize(static_cast<std::size_t>(count));
  queue_storage_.resize(static_cast<std::size_t>(count) * config.control_queue);
  for (int k = 0; k < count; ++k)
    connections[static_cast<std::size_t>(k)].control = ControlQueue(
        std::span(queue_storage_)
            .subspan(static_cast<std::size_t>(k) * config.control_queue, config.control_queue));
  free_connections.reserve(static_cast<std::size_t>(count));
  for (int k = count - 1; k >= 0; --k) free_connections.push_back(static_cast<std::uint16_t>(k));
}

void RelayState::UpdateGauges() {
  counters.sessions.Set(static_cast<std::uint64_t>(sessions.open_count()));
  counters.participants.Set(connections.size() - free_connections.size());
}

void RelayState::Drop(protocol::DropReason reason, const RawAddress& from) {
  counters.drops[static_cast<int>(reason)].Add();
  std::uint64_t suppressed = 0;
  if (GetLogLevel() <= LogLevel::kDebug && drop_log_.Allow(&suppressed)) {
    char host[64] = "?";
    asio::ip::udp::endpoint ep;
    std::memcpy(ep.data(), &from.storage, std::min<std::size_t>(from.length, sizeof(sockaddr_in6)));
    std::snprintf(host, sizeof host, "%s:%u", ep.address().to_string().c_str(), ep.port());
    FACECAST_LOG_DEBUG("dropped a datagram from %s: %s (%llu similar lines suppressed)", host,
                       protocol::ToString(reason), static_cast<unsigned long long>(suppressed));
  }
}

}  // namespace facecast::server
