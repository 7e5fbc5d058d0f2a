// The session name as the fixed layouts carry it (the layout-2 private token and challenge token;
// PROTOCOL.md, "Connect token"): one Serialize for both, private to facecast::protocol.
#pragma once

#include <algorithm>
#include <type_traits>

#include "facecast/protocol/token.h"
#include "facecast/shared/byte_stream.h"

namespace facecast::protocol {

// Its length (1..63), then 63 bytes: the name and zero padding. A reader zeroes what follows the
// name, whatever the padding held, so two equal names compare equal byte for byte.
template <typename Stream>
void SerializeSessionName(Stream& s, StreamRef<Stream, SessionName> n) {
  s.Uint(n.size, "session name length");
  s.Check(n.size >= 1 && n.size <= kMaxSessionNameBytes, "session name length 1..63");
  s.Bytes(n.bytes, "session name");
  if constexpr (std::is_same_v<Stream, ByteReader>) {
    if (s.ok()) std::fill(n.bytes.begin() + n.size, n.bytes.end(), std::uint8_t{0});
  }
}

}  // namespace facecast::protocol
