// HOST:PORT as every Facecast command line, config file and connect token writes it, parsed by one
// rule:
//   HOST  a numeric IPv4 address (127.0.0.1, 0.0.0.0), `localhost` (taken as 127.0.0.1), or a
//         numeric IPv6 address in brackets ([::1], [::]); host names are not resolved.
//   PORT  1..65535, or 0 ("any free port") where the caller allows it.
// Errors say what was expected and quote what was given, without naming a flag: the caller adds
// which flag or field it was.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "facecast/shared/status.h"

namespace facecast {

struct Endpoint {
  std::string host;  // Numeric, without brackets ("127.0.0.1", "::1").
  std::uint16_t port = 0;
  bool ipv6 = false;

  std::string ToString() const;  // "127.0.0.1:40000", "[::1]:40000".
};

enum class PortZero { kRefused, kAllowed };

Result<Endpoint> ParseHostPort(std::string_view text, PortZero zero = PortZero::kRefused);

}  // namespace facecast
