// Where a client gets its connect tokens when they come from a token service (`facecast-token
// serve`, server/README.md "Token service") instead of a file: it POSTs
// {"participant": N, "role": ...} to the session's token URL and gets the 448-byte token back
// (Accept: application/octet-stream). Client asks again by itself whenever it lands in
// State::kNeedToken (expiry, server lost, server draining).
//
// Thread-safety: free functions on caller-owned data; FetchToken blocks up to timeout_ms.
#pragma once

#include <cstdint>
#include <string>

#include "facecast/client/engine.h"
#include "facecast/protocol/token.h"
#include "facecast/shared/status.h"

namespace facecast::client {

struct TokenSource {
  std::string url;  // http://HOST:PORT/v1/sessions/NAME/tokens
  std::uint32_t participant_id = 0;
  protocol::Role role = protocol::Role::kPublish;
  std::string bearer;  // Sent as "Authorization: Bearer ..." when not empty.
  int timeout_ms = 1000;
  bool empty() const { return url.empty(); }
  // The URL's form, the participant id; errors say what was expected.
  Status Validate() const;
};

// One request. Errors name the URL and quote the service's reason ({"error": ...}).
Result<protocol::ConnectToken> FetchToken(const TokenSource& source);

// Fetches the first token into `options` and turns on refresh_token_on_loss: what a tool does
// before Client::Create(options, source) and its ConnectionWatch(options).
Status UseTokenSource(const TokenSource& source, EngineOptions* options);

}  // namespace facecast::client
