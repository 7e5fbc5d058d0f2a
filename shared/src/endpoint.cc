#include "facecast/shared/endpoint.h"

#include <arpa/inet.h>
#include <netinet/in.h>

#include <charconv>

namespace facecast {

std::string Endpoint::ToString() const {
  return (ipv6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

Result<Endpoint> ParseHostPort(std::string_view text, PortZero zero) {
  const std::string quoted = "'" + std::string(text) + "'";
  const std::string expected =
      "expected HOST:PORT with a numeric IPv4 host, localhost or a bracketed IPv6 host "
      "(127.0.0.1:40000, localhost:40000, [::1]:40000), got " +
      quoted;
  Endpoint endpoint;
  std::string_view host, port;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string_view::npos || close + 1 >= text.size() || text[close + 1] != ':')
      return Status::Error(expected);
    host = text.substr(1, close - 1);
    port = text.substr(close + 2);
    endpoint.ipv6 = true;
  } else {
    const auto colon = text.rfind(':');
    if (colon == std::string_view::npos || colon == 0) return Status::Error(expected);
    host = text.substr(0, colon);
    port = text.substr(colon + 1);
    // An unbracketed IPv6 address would be split at its last colon: refuse it rather than guess.
    if (host.find(':') != std::string_view::npos) return Status::Error(expected);
  }
  unsigned value = 0;
  const auto [end, error] = std::from_chars(port.data(), port.data() + port.size(), value);
  const unsigned lowest = zero == PortZero::kAllowed ? 0 : 1;
  if (port.empty() || error != std::errc() || end != port.data() + port.size() || value < lowest ||
      value > 65535) {
    return Status::Error("expected a port in " + std::to_string(lowest) + "..65535 in " + quoted);
  }
  endpoint.port = static_cast<std::uint16_t>(value);
  endpoint.host = std::string(host);
  if (!endpoint.ipv6 && endpoint.host == "localhost") endpoint.host = "127.0.0.1";
  unsigned char address[sizeof(in6_addr)];
  if (inet_pton(endpoint.ipv6 ? AF_INET6 : AF_INET, endpoint.host.c_str(), address) != 1)
    return Status::Error(expected);
  return endpoint;
}

}  // namespace facecast
